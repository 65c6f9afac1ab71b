"""Round trip: a "true" Kruk on the stand, its trajectory as a CSV log, the nominal Kruk
calibrated from it recovers the true friction, inertia, lag and noise."""
import time

import pytest

from rotortune.airframe.vehicle import load_vehicle
from rotortune.logs import read_log
from rotortune.sim.run import simulate
from rotortune.sim.signals import Scenario
from rotortune.verify.calibrate import calibrate, calibrated_vehicle

TRUE = {"viscous_nms_rad": 0.4, "coulomb_nm": 0.1, "inertia_scale": 1.25, "rise_s": 0.08,
        "fall_s": 0.12, "attitude_rad": 0.006, "rate_rad_s": 0.06}
#: relative tolerances: inertia and noise are pinned down by a 4 s PRBS on the stand; the
#: friction and the split of the lag between rise and fall less so (the stiff loop masks them)
TOLERANCE = {"viscous_nms_rad": 0.2, "coulomb_nm": 0.3, "inertia_scale": 0.05, "rise_s": 0.2,
             "fall_s": 0.2, "attitude_rad": 0.1, "rate_rad_s": 0.1}
COLUMNS = ("time=time_s:s,pitch_sp=ref_pitch_rad:rad,pitch=meas_pitch_rad:rad,"
           "pitch_rate=meas_pitch_rate_rad_s:rad/s")


@pytest.fixture(scope="module")
def stand_log(tmp_path_factory):
    nominal = load_vehicle("kruk")
    true = calibrated_vehicle(nominal, TRUE, ("noise", "friction", "inertia", "lag"))
    sc = Scenario.from_dict({"name": "round trip", "duration_s": 4.0, "signals": {"pitch": {
        "type": "prbs", "t0_s": 0.2, "amplitude_deg": 8, "bit_s": 0.25, "order": 5}}})
    tr = simulate(true, sc, plant="stand", seed=2)
    path = tr.to_csv(tmp_path_factory.mktemp("rt") / "true.csv")
    return nominal, read_log(path, COLUMNS)


def test_round_trip_recovers_the_true_vehicle(stand_log, tmp_path):
    nominal, log = stand_log
    t = time.perf_counter()
    cal = calibrate(nominal, log, out=tmp_path / "kruk.calibrated.yaml")
    wall = time.perf_counter() - t
    for k, want in TRUE.items():
        assert cal.values[k] == pytest.approx(want, rel=TOLERANCE[k]), k
    assert cal.cost_after < 0.1 * cal.cost_before
    assert cal.after.metrics["pitch"].rmse < 0.3 * cal.before.metrics["pitch"].rmse
    assert wall < 30
    # the file: beside, header with the log's sha256, loads to the calibrated values
    text = (tmp_path / "kruk.calibrated.yaml").read_text()
    assert log.source.name in text and "sha256" in text.splitlines()[2]
    spec = load_vehicle(tmp_path / "kruk.calibrated.yaml").spec
    assert spec.stand.viscous_nms_rad == pytest.approx(cal.values["viscous_nms_rad"], rel=1e-4)
    assert spec.inertia_kgm2.yy == pytest.approx(0.37 * cal.values["inertia_scale"], rel=1e-4)
    assert spec.motor_lag.rise_s == pytest.approx(cal.values["rise_s"], rel=1e-3)


def test_never_over_the_source(stand_log, tmp_path):
    from rotortune.airframe.vehicle import bundled_vehicle_path
    from rotortune.core.errors import InputError

    nominal, log = stand_log
    with pytest.raises(InputError, match="will not overwrite"):
        calibrate(nominal, log, ("friction",), out=bundled_vehicle_path("kruk"))


def test_friction_needs_the_stand(stand_log):
    from rotortune.core.errors import InputError

    nominal, log = stand_log
    with pytest.raises(InputError, match="stand"):
        calibrate(nominal, log, ("friction",), plant="full", write=False)
