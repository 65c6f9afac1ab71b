"""Test helpers: hand-made unit models and vehicle files with known answers, shared data."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rotortune.propulsion.model import ValidityBox
from rotortune.propulsion.model_file import save_model
from rotortune.propulsion.polynomial import PolynomialModel

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
#: the reason every real-data test gives when ../shared/data is absent (the run's summary
#: counts them: tests/conftest.py)
SHARED_DATA_ABSENT = f"shared real recordings not available: {SHARED_DATA} is absent"
needs_shared_data = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason=SHARED_DATA_ABSENT)


def shared_data(*parts: str) -> Path:
    """A path under ../shared/data, or skip the test with the reason when it is absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(SHARED_DATA_ABSENT if not SHARED_DATA.is_dir() else
                    f"shared real recording not available: {path} is absent")
    return path


def square_law_single(k: float, q: float) -> PolynomialModel:
    """thrust = k d², torque = q d², independent of voltage (valid 10-30 V)."""
    return PolynomialModel("single", ValidityBox((0.0, 10.0), (1.0, 30.0)), {}, (2, 0),
                           {"thrust_n": np.array([[0.0], [0.0], [k]]),
                            "torque_nm": np.array([[0.0], [0.0], [q]])})


def square_law_coaxial(k: float, q: float, wake: float = 0.8) -> PolynomialModel:
    """thrust = k (du² + wake dl²), net torque = q (du² - dl²)."""
    t = np.zeros((3, 3, 1))
    t[2, 0, 0], t[0, 2, 0] = k, wake * k
    m = np.zeros((3, 3, 1))
    m[2, 0, 0], m[0, 2, 0] = q, -q
    return PolynomialModel("coaxial", ValidityBox((0.0, 0.0, 10.0), (1.0, 1.0, 30.0)), {},
                           (2, 2, 0), {"thrust_n": t, "torque_nm": m})


def quad_x_doc(arm: float = 0.2, mass: float = 2.0) -> dict:
    """A quad X of four single units at (±arm, ±arm, 0), PX4 motor order and spins.

    Its motors idle at duty 0 (``idle_duty: 0``): the hand-made models have no bench to take
    an ESC start threshold from, and the known answers use the whole duty range."""
    units = []
    for i, (x, y, spin) in enumerate([(arm, arm, "ccw"), (-arm, -arm, "ccw"),
                                      (arm, -arm, "cw"), (-arm, arm, "cw")]):
        units.append({"name": f"m{i}", "kind": "single", "model": "models/single.json",
                      "position_m": [x, y, 0.0], "motors": [i], "spin": spin,
                      "idle_duty": 0.0})
    return {"name": "quad", "mass_kg": mass,
            "inertia_kgm2": {"xx": 0.02, "yy": 0.02, "zz": 0.035},
            "battery": {"cells": 4, "voltage_full_v": 16.8, "voltage_empty_v": 14.0},
            "units": units}


def write_vehicle(folder: Path, doc: dict, models: dict[str, PolynomialModel]) -> Path:
    """Write models/<name>.json and vehicle.yaml into `folder`; return the vehicle path."""
    for name, model in models.items():
        save_model(model, folder / "models" / f"{name}.json")
    path = folder / "vehicle.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def python_control_cascade(gain_per_inertia: float, kth: float, pi, d, dt: float, n: int,
                           step: float, rate_filter=None) -> np.ndarray:
    """Angle response to a step of `step` of the discrete single-axis cascade built with
    python-control: the plant theta'' = gain_per_inertia u held over each period (ZOH), and
    u = PI (kth (r - theta) - F omega) + D F omega with `pi` and `d` (on the measured rate)
    given as discrete transfer functions and F the gyro filter `rate_filter` (default none).
    The independent reference of the kernel's axis loop."""
    import control as ct

    plant = ct.c2d(ct.ss([[0, 1], [0, 0]], [[0], [gain_per_inertia]], np.eye(2), 0), dt, "zoh")
    plant = ct.ss(plant.A, plant.B, plant.C, plant.D, dt, inputs="u",
                  outputs=["theta", "omega"])
    c_r = ct.tf2ss(ct.minreal(pi * kth, verbose=False))
    c_w = ct.tf2ss(ct.minreal((-pi + d) * (1 if rate_filter is None else rate_filter),
                              verbose=False))
    c_r = ct.ss(c_r.A, c_r.B, c_r.C, c_r.D, dt, inputs="e_theta", outputs="u_r")
    c_w = ct.ss(c_w.A, c_w.B, c_w.C, c_w.D, dt, inputs="omega", outputs="u_w")
    err = ct.summing_junction(inputs=["r", "-theta"], output="e_theta", dt=dt)
    add = ct.summing_junction(inputs=["u_r", "u_w"], output="u", dt=dt)
    loop = ct.interconnect([plant, c_r, c_w, err, add], inputs="r", outputs="theta", dt=dt)
    return ct.forced_response(loop, np.arange(n) * dt, np.full(n, step)).outputs


def step_scenario(axis: str, amplitude: float, duration_s: float, t0_s: float = 0.0):
    """A single-axis step scenario (rad, or m for ``vertical``) on the axis plant."""
    from rotortune.sim.signals import Scenario

    channel, key = (("altitude", "amplitude_m") if axis == "vertical"
                    else (axis, "amplitude_deg"))
    value = amplitude if axis == "vertical" else float(np.rad2deg(amplitude))
    return Scenario.from_dict({"name": f"{axis} step", "duration_s": duration_s, "plant": "axis",
                               "axis": axis, "signals": {channel: {
                                   "type": "step", "t0_s": t0_s, key: value}}})


def bundled_copy(name: str, path: Path, edit_unit) -> Path:
    """Write to `path` a copy of a bundled vehicle file whose units `edit_unit(unit)` changed
    in place (a dict each, its ``model`` already an absolute path to the bundled model)."""
    import yaml

    from rotortune.airframe.vehicle import bundled_vehicle_path

    src = bundled_vehicle_path(name)
    doc = yaml.safe_load(src.read_text(encoding="utf-8"))
    for unit in doc["units"]:
        unit["model"] = str((src.parent / unit["model"]).resolve())
        edit_unit(unit)
    path = Path(path)
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def without_rotors(name: str, folder: Path) -> Path:
    """A copy of a bundled vehicle file with its units' ``rotor`` sections taken out (the
    rotors' momentum left out of the plant), its model paths pointing at the bundled models."""
    return bundled_copy(name, Path(folder) / f"{name}-without-rotors.yaml",
                        lambda unit: unit.pop("rotor", None))



def rate_loop_model_gap(vehicle, g: np.ndarray, n: int = 800, amp: float = 0.05):
    """The roll rate loop's linear model (`loop_model`, closed, at the nominal full-battery
    corner, motor lag at its `equivalent_lag`) against the kernel's response to a rate step
    of `amp` (less its run without one): (the largest gap over the run as a share of the
    kernel's largest response, the model's `LoopPlant`). A firmware's collective is held at
    the corner's hover."""
    from rotortune.control.layout import F0, F_HOVER
    from rotortune.dynamics.compile import SimOptions, options_vector
    from rotortune.dynamics.kernel import N_CHANNELS, N_NOISE, run_batch
    from rotortune.dynamics.layout import O_V0
    from rotortune.sim.run import compiled, hover_state, plant_arrays
    from rotortune.tuning.margins import (
        corner_plant,
        corners,
        equivalent_lag,
        hover_point,
        loop_model,
    )
    from rotortune.tuning.robust import robust_set

    cv = compiled(vehicle)
    rate = vehicle.spec.loop_rate_hz
    tau = equivalent_lag(*cv.motor_lag_s)
    opts = SimOptions(noise=False, inner_only=True, motor_lag_s=(tau, tau))
    corner = next(c for c in corners(robust_set("nominal")) if c.battery == "full")
    plant = corner_plant(vehicle, g, "roll", corner, opts)
    model = loop_model(g, "roll", plant, "inner", reduce=False).closed()
    g = g.copy()
    g[F0 + F_HOVER] = hover_point(cv, g, corner.voltage_v(cv)).collective
    out = []
    for a in (amp, 0.0):
        ref = np.zeros((n, 4))
        ref[n // 10:, 0] = a
        o = options_vector(cv, "roll", rate, n / rate, opts, vehicle.spec.sensors.gyro_cutoff_hz)
        o[O_V0] = corner.voltage_v(cv)
        true = np.zeros((1, n, N_CHANNELS))
        run_batch(plant_arrays(cv), g[None], o, ref, np.zeros((n, N_NOISE)), np.zeros(N_NOISE),
                  hover_state(ref, True), true, np.zeros(1, dtype=np.int64),
                  np.zeros(1, dtype=np.int64), np.zeros(1), np.zeros(1),
                  np.zeros(1, dtype=np.int64))
        out.append(true[0, :, 3])
    kern = out[0] - out[1]
    x = np.zeros(model.a.shape[0])
    lin = np.zeros(n)
    r = np.zeros(n)
    r[n // 10:] = amp
    for i in range(n):
        lin[i] = model.c[2] @ x + model.d[2, 0] * r[i]
        x = model.a @ x + model.b[:, 0] * r[i]
    return float(np.abs(kern - lin).max() / np.abs(kern).max()), plant
