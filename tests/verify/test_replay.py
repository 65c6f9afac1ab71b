"""Log to scenario: the shared real logs, bad logs, the EFREI bench, the verify command."""
import json

import numpy as np
import pytest

from cases import shared_data
from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.errors import InputError
from rotortune.logs import EFREI_1DOF, read_log
from rotortune.verify import replay_scenario, run_replay, verify
from rotortune.verify.replay import parse_window


@pytest.fixture(scope="module")
def kruk():
    return load_vehicle("kruk")


def test_px4_sample_attitude_setpoints_become_tables(kruk):
    log = read_log(shared_data("logs", "px4", "sample.ulg"))
    rp = replay_scenario(log, kruk, plant="full", window=(10.0, 12.0))
    assert rp.axes == ("roll", "pitch", "yaw")
    assert len(rp.time) == 801 and rp.time[1] == 1 / 400
    ref = rp.scenario.reference(rp.time)
    np.testing.assert_allclose(ref["pitch_rad"], rp.setpoint["pitch"], atol=1e-9)
    assert abs(rp.t0_s - 10.0) < 0.02
    # the initial attitude is the log's first measurement
    from scipy.spatial.transform import Rotation
    w, x, y, z = rp.state0[:4]
    roll = Rotation.from_quat([x, y, z, w]).as_euler("ZYX")[2]
    assert roll == pytest.approx(rp.measured["roll"][0], abs=2e-3)
    tr = run_replay(kruk, rp, kruk.spec.controller)
    assert tr.stable and tr.steps == 801


def test_px4_log_flies_its_own_parameters(kruk):
    from rotortune.control.layout import G_OUTER, G_P
    from rotortune.dynamics.compile import gains_vector
    from rotortune.verify.replay import flown_gains

    log = read_log(shared_data("logs", "px4", "sample.ulg"))
    ctl, notes = flown_gains(kruk, log)
    assert ctl.structure == "px4" and "px4 parameters" in notes[0]
    g = gains_vector(ctl, kruk)  # the log's MC_ROLLRATE_P 0.14 and MC_ROLL_P 6.5 (README)
    assert g[G_P] == pytest.approx(0.14 * ctl.params.get("MC_ROLLRATE_K", 1.0))
    assert g[G_OUTER] == pytest.approx(6.5)
    r = verify(kruk, log, plant="full", window=(10, 11))
    assert r.comparison.stable and "gains from the log's px4 parameters" in r.notes


def test_ardupilot_truncated_log_replays(kruk):
    log = read_log(shared_data("logs", "ardupilot", "backend_log_80k.bin"))
    rp = replay_scenario(log, kruk, plant="full")
    # flown in STABILIZE (MODE 0): the pilot's throttle, not a held altitude, so CTUN's
    # DAlt is not a setpoint the vertical loop followed: that axis is skipped, with a note
    assert set(rp.axes) == {"roll", "pitch", "yaw"}
    assert any(n.startswith("vertical: ") and "skipped" in n for n in rp.notes)
    assert len(rp.time) > 100


def test_missing_setpoint_is_named(kruk, tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("t,roll\n0,1\n0.1,2\n0.2,3\n")
    log = read_log(path, "time=t:s,roll=roll:deg")
    with pytest.raises(InputError, match="no roll setpoint 'roll_sp_rad'"):
        replay_scenario(log, kruk, plant="full", axis="roll")
    with pytest.raises(InputError, match="no pitch setpoint 'pitch_sp_rad' and measurement"):
        replay_scenario(log, kruk, plant="stand")
    with pytest.raises(InputError, match="T0:T1"):
        parse_window("3")


def test_efrei_closed_loop_log_to_scenario():
    log = read_log(shared_data("stand", "efrei-1dof", "trip_2023-03-22-11h40.csv"), EFREI_1DOF)
    rp = replay_scenario(log, load_vehicle("efrei-1dof"), plant="stand")
    assert rp.axes == ("pitch",) and len(rp.time) == 1502  # 30.02 s at 50 Hz
    assert np.rad2deg(rp.setpoint["pitch"][0]) == pytest.approx(55.0)
    # the PID's logged terms travel with the replay (in rad): error, sum, change
    assert np.rad2deg(rp.terms["pid_integral_rad"][0]) == pytest.approx(52.21)


def test_verify_command_writes_numbers(tmp_path):
    from typer.testing import CliRunner

    from rotortune.cli import app
    from rotortune.sim.run import simulate

    tr = simulate("kruk", "pitch-doublet", plant="stand", seed=1)
    tr.to_csv(tmp_path / "stand.csv")
    cols = "time=time_s:s,pitch_sp=ref_pitch_rad:rad,pitch=meas_pitch_rad:rad"
    r = CliRunner().invoke(app, ["verify", "kruk", "--log", str(tmp_path / "stand.csv"),
                                 "--columns", cols, "--window", "0:2", "--out",
                                 str(tmp_path / "out"), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["comparison"]["stable"] and d["comparison"]["axes"]["pitch"]["rmse_deg"] < 1.0
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["comparison.csv", "comparison.png", "run.json", "verify.json"]
    r = CliRunner().invoke(app, ["verify", "kruk", "--log", str(tmp_path / "nothing.csv")])
    assert r.exit_code == 1 and "no such log file" in r.output


def test_a_flight_structure_calibrates_on_one_log_and_predicts_another(tmp_path):
    from rotortune.pipeline.reference import stand_log_path
    from rotortune.sim.run import simulate

    path, columns = stand_log_path("kruk")  # the synthetic "true" Kruk's stand log
    tr = simulate("kruk", "pitch-doublet", plant="stand", seed=3)  # the nominal Kruk's run
    tr.to_csv(tmp_path / "other.csv")
    other = tmp_path / "other.csv"
    cols = "time=time_s:s,pitch_sp=ref_pitch_rad:rad,pitch=meas_pitch_rad:rad"
    r = verify("kruk", path, columns=columns, calibrate=("friction",), window=(0, 3),
               out=tmp_path, predict=[read_log(other, cols)])
    d = r.to_dict()
    assert list(d)[0] == "predictions" and len(r.predictions) == 1
    held = r.predictions[0].metrics["pitch"]
    # predicted with the calibrated (true-like) friction, the nominal Kruk's own run is
    # followed less well than with the nominal file it came from
    nominal = verify("kruk", read_log(other, cols)).comparison.metrics["pitch"]
    assert r.predictions[0].stable and held.rmse > nominal.rmse
    assert "frozen prediction" in r.predictions[0].label
