"""The EFREI 1-DOF bench: a stand model of that rig, and its recordings replayed through it.

The bench (one motor at the tip of an arm pivoting from hanging vertical) logs its PID's
error terms (``Erreur P/I/D``: the error, its running sum and its difference, in degrees).
Weighted by the PID gains they give the command the bench sent its ESC; `replay_efrei`
drives the stand model open loop with that command, mapped to duty by an affine map fitted
with the stand's friction, inertia scale and motor lag, and compares the arm angle.

Examples
--------
>>> import tempfile
>>> bench = load_vehicle(efrei_vehicle_path())
>>> bench.name, bench.spec.stand.axis, bench.spec.loop_rate_hz, bench.n_motors
('efrei-1dof', 'pitch', 50.0, 1)

Three rows of a recording (the bench writes ``;`` and decimal commas), and the command its
default PID sent, 0.001 P + 0.018 I + 0.1 D:

>>> rows = ["Consigne Angle (°);Time (ms);Position Angulaire X (°);"
...         "Erreur P (°);Erreur I (°);Erreur D (°)",
...         "60;1000;0,0;60;0;0", "60;1020;1,5;58,5;60;-1,5", "60;1040;4,0;56;118,5;-2,5"]
>>> with tempfile.TemporaryDirectory() as tmp:
...     path = Path(tmp) / "trip.csv"
...     _ = path.write_text("\\n".join(rows) + "\\n", encoding="utf-8")
...     t, u = recorded_command(path)
...     log = read_log(path, EFREI_1DOF)
>>> t, u.round(4)
(array([0.  , 0.02, 0.04]), array([0.06  , 0.9885, 1.939 ]))
>>> log.axes()
{'pitch': ('pitch_sp_rad', 'pitch_rad')}
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from rotortune.airframe.vehicle import Vehicle, load_vehicle
from rotortune.control.layout import N_GAINS
from rotortune.core.errors import InputError
from rotortune.core.text_table import decode_table, split_table
from rotortune.core.units import G0
from rotortune.dynamics.compile import SimOptions
from rotortune.logs import EFREI_1DOF, read_log
from rotortune.verify.compare import Comparison, compare
from rotortune.verify.replay import replay_scenario, start_value

#: The bench firmware's default PID gains (on the angle in degrees, per 20 ms sample).
PID_DEFAULTS = {"kp": 0.001, "ki": 0.018, "kd": 0.1}
_TERMS = {"p": "erreur p", "i": "erreur i", "d": "erreur d"}


def efrei_vehicle_path() -> Path:
    """The bundled stand model of the EFREI bench (geometry assumed: see its header)."""
    return Path(str(resources.files("rotortune") / "data" / "efrei-1dof" / "vehicle.yaml"))


def recorded_command(path: str | Path, gains: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(time s from the first row, command) of an EFREI recording:
    ``kp * Erreur P + ki * Erreur I + kd * Erreur D`` with `gains` (default the firmware's).

    Raises
    ------
    InputError
        When a P, I or D column is missing or holds a non-number.
    """
    gains = {**PID_DEFAULTS, **(gains or {})}
    path = Path(path)
    notes: list[str] = []
    text = decode_table(path, notes, "an EFREI bench recording")
    _, header, rows, sep = split_table(path, text, None, notes)
    keys = [" ".join((h or "").split()).casefold() for h in header or []]
    cols = {}
    for term, prefix in {**_TERMS, "t": "time (ms)"}.items():
        j = next((k for k, h in enumerate(keys) if h.startswith(prefix)), None)
        if j is None:
            raise InputError(f"no '{prefix}' column: not an EFREI bench recording "
                             f"(columns: {', '.join(header or [])})", file=path)
        cols[term] = j
    values: dict[str, list[float]] = {t: [] for t in cols}
    for line, row in rows:
        for term, j in cols.items():
            cell = row[j].strip().replace(",", ".") if j < len(row) else ""
            try:
                values[term].append(float(cell) if cell else math.nan)
            except ValueError:
                raise InputError(f"'{row[j]}' is not a number", file=path, line=line,
                                 column=header[j]) from None
    t = np.asarray(values["t"]) * 1e-3
    u = (gains["kp"] * np.asarray(values["p"]) + gains["ki"] * np.asarray(values["i"])
         + gains["kd"] * np.asarray(values["d"]))
    return t - t[0], u


@dataclass(frozen=True)
class EfreiReplay:
    """An EFREI recording replayed open loop through the stand model.

    Attributes
    ----------
    comparison : Comparison (after the fit)
    initial : Comparison with the starting guess of the command map
    values : fitted ``command_offset``, ``command_span``, ``command_power``,
        ``command_start`` (duty = ((u - offset) / span) ** power from the ESC's start
        threshold on, zero below),
        ``viscous_nms_rad``, ``coulomb_nm``, ``inertia_scale``, ``rise_s``, ``fall_s``
    offset_deg : the angle read with the arm hanging at rest (taken as the sensor's zero)
    evaluations, wall_s, notes
    """

    comparison: Comparison
    initial: Comparison
    values: dict
    offset_deg: float
    evaluations: int
    wall_s: float
    notes: tuple = field(default_factory=tuple)

    def to_dict(self) -> dict:
        from rotortune.verify.compare import json_number

        return {"values": {k: json_number(v, 6) for k, v in self.values.items()},
                "offset_deg": json_number(self.offset_deg, 3),
                "initial": self.initial.to_dict()["axes"],
                "fitted": self.comparison.to_dict()["axes"],
                "evaluations": self.evaluations, "wall_s": json_number(self.wall_s, 2),
                "notes": list(self.notes)}


def replay_efrei(path: str | Path, *, vehicle: Vehicle | str | Path | None = None,
                 gains: dict | None = None, fit: bool = True,
                 window: tuple[float | None, float | None] | None = None,
                 max_evaluations: int = 400) -> EfreiReplay:
    """Replay an EFREI bench recording open loop through the stand model.

    The recorded command (`recorded_command`) becomes the motor duty through
    ``duty = clip((u - command_offset) / command_span, 0, 1) ** command_power``: the bench's
    ESC calibration, its thrust curve and the gains of a recording made with other than the
    default PID are unknown, so the map (and the ESC's start threshold) is fitted per
    recording, together with the stand friction, an inertia scale and the motor lag (least
    squares on the arm angle). The first reading, with the arm hanging at rest, is the
    sensor's zero.
    """
    import time

    from scipy.optimize import least_squares

    from rotortune.verify.calibrate import ReplayEvaluator

    start = time.perf_counter()
    vehicle = load_vehicle(vehicle or efrei_vehicle_path()) if not isinstance(
        vehicle, Vehicle) else vehicle
    log = read_log(path, EFREI_1DOF)
    rp = replay_scenario(log, vehicle, plant="stand", window=window)
    t_cmd, u = recorded_command(path, gains)
    axis = rp.axes[0]
    offset = start_value(rp.measured[axis])
    state0 = rp.state0.copy()
    state0[:4] = (1.0, 0.0, 0.0, 0.0)
    rp = replace(rp, measured={axis: rp.measured[axis] - offset}, state0=state0,
                 notes=rp.notes + (f"first reading {np.rad2deg(offset):.2f} deg (arm hanging "
                                   "at rest) taken as the sensor's zero",))
    cmd = np.interp(rp.t0_s + rp.time, t_cmd, u)
    y = rp.measured[axis]

    # starting guess: lift-off where the arm first leaves rest, span from the final hold
    spec = vehicle.spec
    stand = spec.stand
    if stand is None:  # replay_scenario has refused a vehicle without one
        raise InputError("the stand plant needs a 'stand' section in the vehicle file",
                         file=vehicle.path, field="stand")
    unit = vehicle.units[0]
    lever = float(np.linalg.norm(unit.arm_m - np.asarray(stand.pivot_offset_m)))
    com = float(np.linalg.norm(stand.pivot_offset_m))
    v_bench = spec.battery.voltage_full_v
    k_full = float(unit.model.thrust(np.ones(1), v_bench)[0])
    tail = slice(int(0.8 * len(y)), None)
    theta_ss = float(np.mean(y[tail]))
    duty_ss = math.sqrt(max(vehicle.mass_kg * G0 * com * math.sin(abs(theta_ss)), 1e-6)
                        / (lever * k_full))
    moved = np.flatnonzero(np.abs(y) > np.deg2rad(3.0))
    u_lift = float(cmd[moved[0]]) if len(moved) else float(np.min(cmd))
    u_ss = float(np.mean(cmd[tail]))
    u0 = u_lift - 0.05 * abs(u_ss - u_lift)
    span0 = max((u_ss - u0) / max(duty_ss, 1e-3), 1e-6)

    width = 0.01 * max(abs(u_ss), 1e-9)  # of the (smoothed) ESC start threshold

    def duty_of(x0, span, power, on):
        gate = 0.5 * (1.0 + np.tanh((cmd - on) / width))
        return (gate * np.clip((cmd - x0) / span, 0.0, 1.0) ** power)[:, None]

    opts = SimOptions(noise=False, voltage_v=v_bench, angle_limit_rad=np.deg2rad(179.0))
    ev = ReplayEvaluator(vehicle, rp, np.zeros(N_GAINS), opts)  # open loop: no gains
    nominal = {"viscous_nms_rad": stand.viscous_nms_rad, "coulomb_nm": stand.coulomb_nm,
               "inertia_scale": 1.0, "rise_s": spec.motor_lag.rise_s if spec.motor_lag else 0.05,
               "fall_s": spec.motor_lag.fall_s if spec.motor_lag else 0.05}
    names = ["command_offset", "command_span", "command_power", "command_start",
             "viscous_nms_rad", "coulomb_nm", "inertia_scale", "rise_s", "fall_s"]
    torque = vehicle.mass_kg * G0 * com
    move = abs(u_ss - u_lift) + 1e-9
    lo = np.array([u_lift - 20 * move, 0.05 * span0, 0.25, u_lift - 2 * move, 0.0, 0.0, 0.2,
                   1e-3, 1e-3])
    hi = np.array([u_ss, 50 * span0, 1.5, u_ss, torque, 0.5 * torque, 5.0, 1.0, 1.0])
    scale = np.array([0.05 * move, 0.05 * span0, 0.05, 0.05 * move, 0.01 * torque,
                      0.01 * torque, 0.1, 0.02, 0.02])
    # start well damped (damping ratio 0.7 about hanging): an undamped start swings the arm
    # over the top, where the fit finds no slope to follow back
    i_pivot = spec.inertia_kgm2.yy + stand.added_inertia_kgm2 + vehicle.mass_kg * com ** 2
    visc0 = max(nominal["viscous_nms_rad"], 1.4 * math.sqrt(torque * i_pivot))
    starts = []
    # the command may map to thrust squared or linearly, from zero at the threshold where
    # the ESC starts the motor or with the motor starting at a fraction of its thrust
    for power, behind in ((1.0, 0.05), (0.5, 0.05), (0.5, 5.0), (1.0, 11.0)):
        x_off = u_lift - behind * move
        span = max((u_ss - x_off) / max(duty_ss, 1e-3) ** (1 / power), 1e-6)
        starts.append(np.clip(np.array([x_off, span, power, u_lift - 0.05 * move,
                                        visc0, nominal["coulomb_nm"],
                                        1.0, nominal["rise_s"], nominal["fall_s"]]), lo, hi))
    x0 = starts[0]

    def run_with(x):
        v = dict(zip(names, x))
        return ev, v, duty_of(v["command_offset"], v["command_span"], v["command_power"],
                              v["command_start"])

    def residual(x):
        _, v, d = run_with(x)
        return ev.residual(v, d)

    notes = list(rp.notes)
    x_fit = x0
    if fit:  # two starts: the command may map to thrust squared or linearly
        best = None
        for x_start in starts:
            res = least_squares(residual, x_start, bounds=(lo, hi), x_scale=scale,
                                diff_step=1e-3, max_nfev=max_evaluations // len(starts))
            if best is None or res.cost < best.cost:
                best = res
        if best is None:  # `starts` holds four starts
            raise AssertionError("no least-squares start")
        x_fit = best.x
        if not best.success:
            notes.append(f"least squares stopped: {best.message}")

    def comparison(x, label):
        _, v, d = run_with(x)
        rec = ev.simulate(v, d)
        sim = rec[: ev.steps, 1]
        return compare(rp.time, rp.setpoint, rp.measured, {axis: sim},
                       stable=ev.steps == ev.n,
                       label=f"EFREI 1-DOF bench, {Path(path).name}: open-loop replay ({label})")

    initial = comparison(x0, "starting guess")
    fitted = comparison(x_fit, "fitted command map, friction, inertia, lag")
    return EfreiReplay(fitted, initial, dict(zip(names, (float(v) for v in x_fit))),
                       float(np.rad2deg(offset)), ev.counter[0], time.perf_counter() - start,
                       tuple(notes))
