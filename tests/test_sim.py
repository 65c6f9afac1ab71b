"""simulate / simulate_batch: hover hold, batches, divergence, options, outputs."""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import load_vehicle
from rotortune.control.gains import load_gains
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.sim.run import run_candidates, simulate, simulate_batch
from rotortune.sim.signals import load_scenario


@pytest.fixture(scope="module", params=["kruk", "falcon-v5"])
def vehicle(request):
    return load_vehicle(request.param)


def hold(tmp_path, seconds=10.0):
    p = tmp_path / "hold.yaml"
    p.write_text(f"name: hold\nduration_s: {seconds}\nplant: full\nsignals: {{}}\n")
    return p


def test_full_plant_holds_hover_with_the_default_gains(vehicle, tmp_path):
    tr = simulate(vehicle, hold(tmp_path), seed=3, plant="full")
    assert tr.stable and tr.steps == 4000
    assert np.max(np.abs(np.rad2deg(tr.true["roll_rad"]))) < 1.0
    assert np.max(np.abs(np.rad2deg(tr.true["pitch_rad"]))) < 1.0
    assert np.max(np.abs(np.rad2deg(tr.true["yaw_rad"]))) < 2.0
    assert np.max(np.abs(tr.true["altitude_m"])) < 0.15
    assert not tr.saturated.any()


def test_builtin_scenarios_track(vehicle):
    for name, axis in (("roll-step", "roll"), ("pitch-doublet", "pitch"), ("yaw-step", "yaw"),
                       ("climb-step", "vertical")):
        tr = simulate(vehicle, name, seed=1)
        ref, y = tr.response(axis)
        assert tr.stable
        assert abs(y[-1] - ref[-1]) < 0.1 * np.max(np.abs(ref))  # settles on the setpoint
    tr = simulate(vehicle, "full-manoeuvre", seed=1)
    assert tr.stable and tr.plant == "full"


def _scaled(ctl, factor, loop="roll"):
    """`ctl` with the rate PID of `loop` multiplied by `factor` (unvalidated: a negative
    factor makes positive feedback, which a vehicle file would refuse)."""
    loops = getattr(ctl, loop)
    rate = loops.rate.model_copy(update={k: factor * getattr(loops.rate, k) for k in "pid"})
    return ctl.model_copy(update={loop: loops.model_copy(update={"rate": rate})})


def test_batch_rows_equal_single_runs_and_divergence_never_raises(vehicle):
    ctl = vehicle.spec.controller
    wild = _scaled(ctl, -5.0)  # positive feedback on the roll rate: diverges
    batch = simulate_batch(vehicle, "roll-step", [ctl, _scaled(ctl, 1.2), wild], seed=5)
    one = simulate(vehicle, "roll-step", ctl, seed=5)
    np.testing.assert_array_equal(batch.true[0, :, 0], one.true["roll_rad"])
    assert batch.stable.tolist() == [True, True, False]
    assert batch.steps[2] < len(batch.time) and np.all(np.isfinite(batch.true))
    bad = simulate(vehicle, "roll-step", wild, seed=5)
    assert not bad.stable and bad.steps == batch.steps[2]
    assert all(np.all(np.isfinite(v)) for v in bad.true.values())
    assert bad.ise("roll") == np.inf  # a diverged run costs infinity, as the cost module says


def test_batch_of_compiled_vectors_equals_the_batch_of_controllers(vehicle):
    ctl = vehicle.spec.controller
    by_controller = simulate_batch(vehicle, "roll-step", [ctl], seed=2)
    by_vector = run_candidates(vehicle, load_scenario("roll-step"),
                               gains_vector(ctl, vehicle)[None], seed=2)
    np.testing.assert_array_equal(by_controller.true, by_vector.true)


def test_seeded_noise(vehicle):
    a = simulate(vehicle, "roll-step", seed=1)
    b = simulate(vehicle, "roll-step", seed=1)
    c = simulate(vehicle, "roll-step", seed=2)
    np.testing.assert_array_equal(a.measured["roll_rad"], b.measured["roll_rad"])
    assert not np.array_equal(a.measured["roll_rad"], c.measured["roll_rad"])
    quiet = simulate(vehicle, "roll-step", options=SimOptions(noise=False))
    np.testing.assert_array_equal(quiet.measured["roll_rad"], quiet.true["roll_rad"])
    sd = np.std(a.measured["roll_rate_rad_s"] - a.true["roll_rate_rad_s"])
    cutoff = vehicle.spec.sensors.gyro_cutoff_hz
    assert sd < vehicle.spec.sensors.noise.rate_rad_s  # the gyro low-pass at `cutoff` Hz
    assert cutoff is not None


def test_battery_modes(vehicle):
    bat = vehicle.spec.battery
    sag = simulate(vehicle, "roll-step", options=SimOptions(voltage="sag", noise=False))
    current = sag.voltage[10:]
    assert np.all(current < bat.voltage_full_v) and np.all(current > bat.voltage_empty_v)
    lin = simulate(vehicle, "roll-step", options=SimOptions(voltage="linear", noise=False))
    assert lin.voltage[0] == pytest.approx(bat.voltage_full_v)
    assert lin.voltage[-1] == pytest.approx(bat.voltage_empty_v, rel=2e-3)
    assert lin.stable and np.all(np.diff(lin.voltage) <= 0)
    # more duty for the same hover thrust on a flatter battery
    assert lin.duty[-1].mean() > lin.duty[0].mean()


def test_compute_delay_and_lag_slow_the_response(vehicle):
    base = simulate(vehicle, "roll-step", options=SimOptions(noise=False, motor_lag=False))
    slow = simulate(vehicle, "roll-step", options=SimOptions(noise=False, compute_delay=True,
                                                                motor_lag_s=(0.05, 0.08)))
    ref, y0 = base.response("roll")
    _, y1 = slow.response("roll")
    assert slow.stable
    t10 = lambda y: base.time[np.argmax(y > 0.1 * ref[-1])]  # noqa: E731
    assert t10(y1) > t10(y0)  # later to start
    assert np.max(y1) > np.max(y0)  # and less damped


def test_outputs_csv_and_figure(vehicle, tmp_path):
    tr = simulate(vehicle, "pitch-doublet", seed=0)
    path = tr.to_csv(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[0] == "time_s" and "true_pitch_rad" in header and "voltage_v" in header
    assert sum(h.startswith("duty_") for h in header) == 8
    assert len(path.read_text().splitlines()) == tr.steps + 1
    png = tmp_path / "run.png"
    tr.plot(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.png"]


def test_gains_file(tmp_path, vehicle):
    p = tmp_path / "gains.yaml"
    p.write_text("controller:\n  roll: {angle: {p: 5.0}, rate: {p: 0.5, i: 0.1, dd: 1}}\n")
    from rotortune.core.errors import InputError

    with pytest.raises(InputError) as info:
        load_gains(p)
    assert info.value.field == "controller.roll.rate.dd" and info.value.line == 2


def test_sag_without_current_falls_back_to_linear_discharge(tmp_path):
    from cases import quad_x_doc, square_law_single, write_vehicle

    v = load_vehicle(write_vehicle(tmp_path, quad_x_doc(),
                                   {"single": square_law_single(30.0, 0.5)}))
    ctl = load_vehicle("falcon-v5").spec.controller
    tr = simulate(v, "roll-step", ctl, options=SimOptions(voltage="sag", noise=False))
    assert tr.voltage[0] == pytest.approx(16.8) and tr.voltage[-1] < 16.8
    assert any("linearly" in n for n in tr.notes)


def test_stand_refuses_a_scenario_on_another_axis():
    from rotortune.core.errors import InputError

    with pytest.raises(InputError, match="stand turns about pitch.*builtin: pitch-doublet"):
        simulate("kruk", "roll-step", plant="stand")
    with pytest.raises(InputError, match="parameter 'axis': the stand turns about pitch, not "
                       "roll: leave it out"):
        simulate("kruk", "pitch-doublet", plant="stand", axis="roll")
    assert simulate("kruk", "pitch-doublet", plant="stand").plant == "stand-pitch"


def test_gains_from_a_firmware_parameter_file(tmp_path):
    from rotortune.control.layout import G_OUTER, G_P, N_GAIN
    from rotortune.firmware.files import write_params

    path = write_params(tmp_path / "flown.params", "px4",
                        {"MC_PITCHRATE_P": 0.11, "MC_PITCHRATE_K": 2.0, "MC_PITCH_P": 5.5})
    ctl = load_gains(path)
    assert ctl.structure == "px4"
    vehicle = load_vehicle("kruk")
    g = gains_vector(ctl, vehicle)
    assert g[N_GAIN + G_P] == pytest.approx(0.22) and g[N_GAIN + G_OUTER] == pytest.approx(5.5)
    tr = simulate(vehicle, "pitch-doublet", path, seed=0)
    assert tr.stable
