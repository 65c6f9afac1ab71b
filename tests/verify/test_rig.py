"""Rig controllers (structure pid / discrete) and rigs replayed with them: hand-computed
controller outputs, scipy's lfilter, the stand loop against solve_ivp, a seesaw rig with one
motor per direction replayed closed and open loop and calibrated, the EFREI recordings
calibrated on one and predicted on the other from the command line."""
import json
import math

import numpy as np
import pytest
import yaml

from cases import shared_data
from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.control.rig import initial_state, rig_command, rig_duty, rig_law
from rotortune.core.errors import InputError
from rotortune.logs import read_log
from rotortune.verify.replay import replay_scenario
from rotortune.verify.rig import override, parse_sets, rig_replay
from rotortune.verify.rig_fit import calibrate_rig, plant_values, rig_comparison


def law_of(section: dict, structure="pid", outputs=None):
    ctl = Controller.model_validate({"structure": structure, structure: section,
                                     "outputs": outputs or [{"motor": 0, "gain": 1.0}]})
    return rig_law(ctl, 2)


def run_law(law, errors, measured=None):
    st = initial_state(law)
    measured = np.zeros(len(errors)) if measured is None else measured
    return [rig_command(law.law, st, e, y) for e, y in zip(errors, measured)]


def test_positional_pid_against_hand_computed_outputs():
    law = law_of({"unit": "rad", "sample_time_s": 0.02, "kp": 2.0, "ki": 0.5, "kd": 1.0,
                  "scale": {"d": 10.0}, "bias": 3.0, "output_max": 12.0})
    u = run_law(law, [1.0, 0.5, -0.25, 0.0])
    # sums 1, 1.5, 1.25, 1.25; changes (from a previous error of 0) 1, -0.5, -0.75, 0.25
    hand = [3 + 2 * 1 + 0.5 * 1 + 10 * 1, 3 + 2 * 0.5 + 0.5 * 1.5 - 10 * 0.5,
            3 - 2 * 0.25 + 0.5 * 1.25 - 10 * 0.75, 3 + 0 + 0.5 * 1.25 + 10 * 0.25]
    hand[0] = min(hand[0], 12.0)  # 15.5 clipped to output_max
    assert u == pytest.approx(hand, abs=1e-12)


def test_degrees_derivative_on_measurement_and_integral_limit():
    law = law_of({"unit": "deg", "sample_time_s": 0.02, "kp": 0.0, "ki": 1.0, "kd": 2.0,
                  "derivative": "measurement", "i_limit": 50.0})
    e = np.deg2rad([30.0, 30.0, 10.0])
    y = np.deg2rad([0.0, 4.0, 5.0])
    u = run_law(law, e, y)
    # sums 30, 50 (limited from 60), 50 (limited); D = -(y - y_prev): 0, -4, -1 (deg)
    assert u == pytest.approx([30.0, 50.0 - 8.0, 50.0 - 2.0], abs=1e-9)


def test_incremental_form_is_the_change_of_the_positional_law():
    gains = {"unit": "rad", "sample_time_s": 0.01, "kp": 1.5, "ki": 0.2, "kd": 0.7}
    e = np.sin(np.arange(40) * 0.3) + 0.1
    pos = np.array(run_law(law_of(gains), e))
    inc = np.array(run_law(law_of({**gains, "form": "incremental"}), e))
    # the velocity form starts from its bias (0) with previous errors 0: its sum is the
    # positional law from zero (e_{-1} = e_{-2} = 0 in both)
    assert inc == pytest.approx(pos, abs=1e-12)
    # by hand, the second step: 1.5 (e1 - e0) + 0.2 e1 + 0.7 (e1 - 2 e0)
    assert inc[1] - inc[0] == pytest.approx(1.5 * (e[1] - e[0]) + 0.2 * e[1]
                                            + 0.7 * (e[1] - 2 * e[0]), abs=1e-12)


def test_discrete_transfer_function_against_scipy_lfilter():
    from scipy.signal import lfilter

    b, a = [0.8, -0.6, 0.05], [2.0, -1.2, 0.3]
    law = law_of({"unit": "rad", "sample_time_s": 0.02, "numerator": b, "denominator": a,
                  "bias": 0.5}, structure="discrete")
    e = np.random.default_rng(3).standard_normal(60)
    assert np.array(run_law(law, e)) == pytest.approx(lfilter(b, a, e) + 0.5, abs=1e-12)


def test_motor_map_one_motor_per_direction_and_around_a_base():
    ctl = Controller.model_validate({"structure": "pid", "pid": {"sample_time_s": 0.01},
                                     "outputs": [
                                         {"motor": 0, "side": "positive", "offset": 0.1,
                                          "gain": 0.2, "max": 0.9},
                                         {"motor": 1, "side": "negative", "offset": 0.1,
                                          "gain": 0.2}]})
    law = rig_law(ctl, 2)
    for u, want in ((1.5, [0.4, 0.1]), (-2.0, [0.1, 0.5]), (10.0, [0.9, 0.1])):
        d = np.zeros(2)
        rig_duty(law.outputs, u, d)
        assert d == pytest.approx(want)
    ctl = override(ctl, {"outputs.1.side": "both", "outputs.1.gain": "-0.2"})
    d = np.zeros(2)
    rig_duty(rig_law(ctl, 2).outputs, 1.0, d)  # around a base duty: 0.1 - 0.2 -> 0
    assert d == pytest.approx([0.3, 0.0])


def test_the_schema_refuses_a_rig_controller_without_its_parts(tmp_path):
    with pytest.raises(ValueError, match="needs its 'outputs' section"):
        Controller.model_validate({"structure": "pid", "pid": {"sample_time_s": 0.02}})
    with pytest.raises(ValueError, match="denominator"):
        Controller.model_validate({"structure": "discrete", "discrete": {
            "sample_time_s": 0.02, "numerator": [1], "denominator": [0, 1]},
            "outputs": [{"motor": 0, "gain": 1}]})
    doc = yaml.safe_load(load_vehicle("efrei-1dof").path.read_text())
    doc["controller"]["outputs"][0]["motor"] = 3
    for unit in doc["units"]:
        unit["model"] = str(load_vehicle("efrei-1dof").path.parent / unit["model"])
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(InputError, match="drive motor\\(s\\) \\[3\\]") as exc:
        load_vehicle(bad)
    assert "bad.yaml" in str(exc.value)
    with pytest.raises(InputError, match="rig controller"):
        from rotortune.dynamics.compile import gains_vector
        gains_vector(load_vehicle("efrei-1dof").spec.controller)
    assert parse_sets(["ki=1", "a.csv:kd=2"]) == {None: {"ki": "1"}, "a.csv": {"kd": "2"}}
    with pytest.raises(InputError, match="KEY=VALUE"):
        parse_sets(["ki"])


# ------------------------------------------------------------------ the stand loop
def step_log(tmp_path, name, setpoint_deg, seconds, rate_hz=50.0, extra=None):
    n = int(seconds * rate_hz)
    rows = ["t,sp,angle" + "".join(f",{k}" for k in (extra or {}))]
    for k in range(n):
        cells = [f"{k / rate_hz:.6f}", f"{setpoint_deg}", "0.0"]
        cells += [f"{v[k]:.9g}" for v in (extra or {}).values()]
        rows.append(",".join(cells))
    path = tmp_path / name
    path.write_text("\n".join(rows) + "\n")
    return path


def test_stand_loop_against_solve_ivp_with_the_pid_stepped_in_python(tmp_path):
    from scipy.integrate import solve_ivp

    v = load_vehicle("efrei-1dof")
    log = read_log(step_log(tmp_path, "step.csv", 40.0, 4.0),
                   "time=t:s,pitch_sp=sp:deg,pitch=angle:deg")
    rr = rig_replay(v, replay_scenario(log, v, plant="stand"), v.spec.controller)
    values = plant_values(v)
    rec, duty, steps, stable = rr.simulate(values)
    assert stable and steps == rr.n
    # the reference: the same bench written out by hand (the vehicle file's numbers)
    pid, out = v.spec.controller.pid, v.spec.controller.outputs[0]
    m, g, c, lever = 0.26, 9.80665, 0.292, 0.40
    inertia = 0.0045 + m * c ** 2
    visc, coul = v.spec.stand.viscous_nms_rad, v.spec.stand.coulomb_nm
    rise, fall = v.spec.motor_lag.rise_s, v.spec.motor_lag.fall_s

    def rhs(t, s, d):
        th, w = s
        torque = 8.0 * d * lever - m * g * c * math.sin(th) - visc * w \
            - coul * math.tanh(w / 0.01)
        return [w, torque / inertia]

    # the simulation's discretisation: the duty held over each of the 4 sub-steps of a
    # 20 ms sample, the motor's first-order lag stepped exactly at their starts
    dt, nsub = 0.02, 4
    h = dt / nsub
    s = [0.0, 0.0]
    d = 0.0
    total = e_prev = 0.0
    angles = []
    for k in range(rr.n):
        angles.append(s[0])
        e = 40.0 - math.degrees(s[0])
        total += e
        u = pid.kp * e + pid.ki * total + pid.kd * (e - e_prev)
        e_prev = e
        cmd = min(max(out.offset + out.gain * u, 0.0), 1.0)
        if k == 0:
            d = cmd  # the run starts with the motor at its first command
        for _ in range(nsub):
            d += (cmd - d) * (1 - math.exp(-h / (rise if cmd > d else fall)))
            s = solve_ivp(rhs, (0, h), s, args=(d,), rtol=1e-11, atol=1e-13).y[:, -1]
    # RK4 at 5 ms against LSODA at 1e-11: 5e-5 rad (0.003 deg) after 4 s of closed loop
    assert np.max(np.abs(rec[:, 0] - np.array(angles))) < 1e-4
    assert np.rad2deg(np.max(rec[:, 0])) > 20.0  # the arm did lift


def seesaw_file(tmp_path, viscous=0.02):
    """A seesaw beam on a pivot 2 cm above its centre of mass, one motor each side pushing
    up: a positive command drives the front motor, a negative one the rear."""
    # its own motor: a square law of 8 N at full duty (thrust and torque)
    doc = json.loads((load_vehicle("efrei-1dof").path.parent / "motor.json").read_text())
    doc["parameters"]["coefficients"] = {"thrust_n": [[0.0], [0.0], [8.0]],
                                         "torque_nm": [[0.0], [0.0], [0.12]]}
    model = tmp_path / "square-motor.json"
    model.write_text(json.dumps(doc))
    doc = {
        "name": "seesaw", "mass_kg": 0.5, "inertia_kgm2": {"xx": 0.002, "yy": 0.02, "zz": 0.02},
        "loop_rate_hz": 100, "battery": {"cells": 6, "voltage_full_v": 24.0,
                                         "voltage_empty_v": 21.0},
        "units": [{"name": "front", "kind": "single", "model": str(model),
                   "position_m": [0.3, 0.0, 0.0], "motors": [0], "spin": "cw"},
                  {"name": "rear", "kind": "single", "model": str(model),
                   "position_m": [-0.3, 0.0, 0.0], "motors": [1], "spin": "ccw"}],
        "motor_lag": {"rise_s": 0.03, "fall_s": 0.05},
        "sensors": {"noise": {"attitude_rad": 0.002, "rate_rad_s": 0.01}},
        "stand": {"axis": "pitch", "pivot_offset_m": [0.0, 0.0, -0.02],
                  "viscous_nms_rad": viscous, "coulomb_nm": 0.002},
        "controller": {"structure": "pid",
                       "pid": {"unit": "deg", "sample_time_s": 0.01, "kp": 0.02, "ki": 0.0005,
                               "kd": 0.3, "derivative": "measurement"},
                       "outputs": [{"motor": 0, "side": "positive", "offset": 0.05,
                                    "gain": 1.0},
                                   {"motor": 1, "side": "negative", "offset": 0.05,
                                    "gain": 1.0}]}}
    path = tmp_path / f"seesaw-{viscous}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_seesaw_replays_closed_and_open_loop_and_calibrates(tmp_path):
    truth = load_vehicle(seesaw_file(tmp_path, viscous=0.05))
    cols = "time=t:s,pitch_sp=sp:deg,pitch=angle:deg"
    # a "real" recording: the true seesaw flown by its PID, with sensor noise
    path = step_log(tmp_path, "template.csv", 15.0, 3.0, rate_hz=100)
    base = rig_replay(truth, replay_scenario(read_log(path, cols), truth, plant="stand"),
                      truth.spec.controller)
    # the law's commands on a noise-free run against the PID by hand (deg; D on the reading)
    quiet, _, _, _ = base.simulate(plant_values(truth))
    y = np.rad2deg(quiet[:4, 0])
    total = 0.0
    for k in range(4):
        total += 15.0 - y[k]
        d = -(y[k] - y[k - 1]) if k else 0.0
        assert quiet[k, 2] == pytest.approx(0.02 * (15.0 - y[k]) + 0.0005 * total + 0.3 * d,
                                            abs=1e-9)
    rec, duty, steps, stable = base.simulate(plant_values(truth), noise=True, seed=4)
    assert stable and np.max(duty[:, 0]) > 0.05 and np.max(duty[:, 1]) > 0.05  # both sides
    reading = np.rad2deg(rec[:, 0]) + 0.1 * np.random.default_rng(0).standard_normal(len(rec))
    rows = ["t,sp,angle,m0,m1"] + [f"{k / 100:.4f},15,{reading[k]:.9g},{duty[k, 0]:.9g},"
                                   f"{duty[k, 1]:.9g}" for k in range(len(rec))]
    real = tmp_path / "seesaw.csv"
    real.write_text("\n".join(rows) + "\n")
    nominal = load_vehicle(seesaw_file(tmp_path, viscous=0.02))
    log = read_log(real, cols + ",motor_0=m0:1,motor_1=m1:1")
    rp = replay_scenario(log, nominal, plant="stand")
    closed = rig_replay(nominal, rp, nominal.spec.controller)
    c = rig_comparison(closed, plant_values(nominal), "nominal")
    assert c.stable and np.rad2deg(c.metrics["pitch"].rmse) < 2.0
    # open loop the recorded duties replay the motion on the true plant (the reading's
    # 0.1 deg noise and its zero aside), and drift away on the wrong friction
    true_rp = replay_scenario(log, truth, plant="stand")
    rmse = {}
    for name, v, r in (("truth", truth, true_rp), ("nominal", nominal, rp)):
        opened = rig_replay(v, r, v.spec.controller, open_loop=True)
        c = rig_comparison(opened, plant_values(v), name)
        rmse[name] = np.rad2deg(c.metrics["pitch"].rmse)
    assert rmse["truth"] < 0.6 < 1.5 < rmse["nominal"]
    cal = calibrate_rig([closed], ("friction",))
    assert cal.values["viscous_nms_rad"] == pytest.approx(0.05, rel=0.15)
    after = cal.after[0].metrics["pitch"]
    assert after.rmse < cal.before[0].metrics["pitch"].rmse
    fitted = {p.name: p for p in cal.fitted}
    assert fitted["viscous_nms_rad"].identifiable and not fitted["viscous_nms_rad"].on_bound
    assert 0 < fitted["viscous_nms_rad"].sd < 0.01


# ------------------------------------------------------------------ the EFREI bench
EFREI_COLUMNS = ("time=Time (ms):ms,pitch_sp=Consigne Angle (°):deg,"
                 "pitch=Position Angulaire X (°):deg,pid_error=Erreur P (°):deg,"
                 "pid_integral=Erreur I (°):deg,pid_derivative=Erreur D (°):deg")
SLOW = "trip_2023-02-13-11h38_default_PID_stage1.csv"
FAST = "trip_2023-03-22-11h40.csv"


def test_efrei_calibrate_on_one_recording_predict_the_other_from_the_cli(tmp_path):
    from typer.testing import CliRunner

    from rotortune.cli import app

    fast, slow = shared_data("stand", "efrei-1dof", FAST), shared_data("stand", "efrei-1dof",
                                                                        SLOW)
    out = tmp_path / "v"
    r = CliRunner().invoke(app, [
        "verify", "efrei-1dof", "--log", str(fast), "--columns", EFREI_COLUMNS,
        "--calibrate", "friction,inertia,lag,thrust,noise", "--predict", str(slow),
        "--set", f"{SLOW}:ki=0.002", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert list(d)[0] == "predictions" and d["mode"] == "closed-loop"
    pred = d["predictions"][0]["axes"]["pitch"]
    fit = d["logs"][0]["axes"]["pitch"]
    # measured (docs/efrei-1dof.md): in-sample 0.47 deg, held out 2.43 deg
    assert fit["rmse_deg"] < 1.0 and fit["ise_ratio"] == pytest.approx(1.0, abs=0.05)
    assert pred["rmse_deg"] < 4.0 and pred["correlation"] > 0.99
    assert pred["ise_ratio"] == pytest.approx(1.0, abs=0.1)
    assert pred["settled_ise_ratio"] is not None and pred["ise_ratio"] is not None
    assert pred["rmse_deg"] > fit["rmse_deg"]  # held out is worse than in-sample
    cal = d["calibration"]
    assert cal["in_sample"] and set(cal["fitted"]) == {
        "viscous_nms_rad", "coulomb_nm", "inertia_scale", "rise_s", "fall_s", "thrust_scale"}
    # the fit pushes the inertia and the lag to their bounds, and says so
    assert cal["fitted"]["inertia_scale"]["on_bound"]
    assert any("inertia_scale ended on its bound" in w for w in cal["warnings"])
    header = (out / "comparison.csv").read_text().splitlines()[0]
    assert header == "time_s,pitch_sp_deg,pitch_real_deg,pitch_sim_deg"
    calibrated = load_vehicle(out / "vehicle.calibrated.yaml")
    assert calibrated.spec.controller.structure == "pid"
    assert (out / "prediction-1.csv").exists()


def test_efrei_open_loop_and_the_slow_recordings_integral_gain():
    v = load_vehicle("efrei-1dof")
    log = read_log(shared_data("stand", "efrei-1dof", SLOW),
                   EFREI_COLUMNS)
    rp = replay_scenario(log, v, plant="stand")
    # the integral sum at the hold: 56 533 (deg x samples) here, 6 367 on the 2023-03-22
    # recording that ran ki 0.018: the same command at the hold needs ki about 0.002
    hold = np.rad2deg(rp.terms["pid_integral_rad"][-300:]).mean()
    assert 0.018 * 6367 / hold == pytest.approx(0.002, rel=0.05)
    ctl = override(v.spec.controller, {"ki": "0.002"})
    closed = rig_comparison(rig_replay(v, rp, ctl), plant_values(v), "file")
    assert closed.stable and np.rad2deg(closed.metrics["pitch"].rmse) < 3.0  # measured 2.16
    opened = rig_replay(v, rp, ctl, open_loop=True)
    u = opened.duty[:, 0]
    # the recorded command through the map: lift-off near 15 s, the hold near 0.18 duty
    assert u[-1] == pytest.approx(0.18, abs=0.03) and u[700] < 0.05
    c = rig_comparison(opened, plant_values(v), "open loop")
    assert c.stable and np.rad2deg(c.metrics["pitch"].rmse) < 8.0  # measured 5.5 deg


def test_a_discrete_law_equal_to_the_pid_flies_the_same_closed_loop(tmp_path):
    # positional PID on the error = (kp + ki + kd - (kp + 2 kd) z^-1 + kd z^-2) / (1 - z^-1)
    kp, ki, kd = 0.02, 0.0005, 0.3
    path = seesaw_file(tmp_path)
    doc = yaml.safe_load(path.read_text())
    doc["controller"]["pid"]["derivative"] = "error"
    pid_file = tmp_path / "pid.yaml"
    pid_file.write_text(yaml.safe_dump(doc))
    doc["controller"] = {"structure": "discrete", "discrete": {
        "unit": "deg", "sample_time_s": 0.01, "numerator": [kp + ki + kd, -(kp + 2 * kd), kd],
        "denominator": [1.0, -1.0]}, "outputs": doc["controller"]["outputs"]}
    tf_file = tmp_path / "tf.yaml"
    tf_file.write_text(yaml.safe_dump(doc))
    log = read_log(step_log(tmp_path, "s.csv", -12.0, 2.0, rate_hz=100),
                   "time=t:s,pitch_sp=sp:deg,pitch=angle:deg")
    runs = []
    for f in (pid_file, tf_file):
        v = load_vehicle(f)
        rr = rig_replay(v, replay_scenario(log, v, plant="stand"), v.spec.controller)
        rec, duty, steps, stable = rr.simulate(plant_values(v))
        assert stable and steps == rr.n
        runs.append((rec, duty))
    (a, da), (b, db) = runs
    assert np.max(np.abs(a[:, 2] - b[:, 2])) < 1e-9  # the same commands
    assert np.max(np.abs(a[:, 0] - b[:, 0])) < 1e-9
    # a negative step: the rear motor pulls the beam down, the front one brakes it
    assert np.rad2deg(a[-1, 0]) == pytest.approx(-12.0, abs=3.0)
    assert np.max(da[:, 1]) > 0.5 and np.max(da[:, 0]) > 0.1


def test_rig_replays_refuse_what_they_cannot_do_with_a_clear_message(tmp_path):
    v = load_vehicle("efrei-1dof")
    log = read_log(step_log(tmp_path, "step.csv", 40.0, 1.0),
                   "time=t:s,pitch_sp=sp:deg,pitch=angle:deg")
    rp = replay_scenario(log, v, plant="stand")
    with pytest.raises(InputError, match="neither motor_N columns nor the positional PID"):
        rig_replay(v, rp, v.spec.controller, open_loop=True)  # nothing to drive it with
    slow = override(v.spec.controller, {"sample_time_s": "0.03"})
    with pytest.raises(InputError, match="not a whole number of the vehicle's control steps"):
        rig_replay(v, rp, slow)
    with pytest.raises(InputError, match="'outputs.5.gain' is not a field of the pid"):
        override(v.spec.controller, {"outputs.5.gain": "1"})
    with pytest.raises(InputError, match="parameter 'sets', field 'pid.kx'"):  # located
        override(v.spec.controller, {"kx": "1"})
    from rotortune.verify import verify

    with pytest.raises(InputError, match="need a rig controller"):
        verify("kruk", log.source, columns="time=t:s,pitch_sp=sp:deg,pitch=angle:deg",
               logs=[log.source])
    # a gains file with the rig's law: the same closed loop as the vehicle file's
    gains = tmp_path / "gains.yaml"
    gains.write_text(yaml.safe_dump({"controller": v.spec.controller.model_dump(
        exclude_none=True)}))
    a = verify(v, log, gains=gains).comparison.metrics["pitch"].rmse
    b = verify(v, log).comparison.metrics["pitch"].rmse
    assert a == b
