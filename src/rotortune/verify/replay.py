"""A recorded log replayed in simulation: its setpoints as the reference, its first sample
as the initial state, the gains the vehicle flew.

`replay_scenario` turns a `Log` (or a window of it) into a `Replay` (a `Scenario` of
piecewise-linear setpoint tables on the vehicle's loop-rate time base, the measured response
on the same base, the initial state); `run_replay` simulates it and returns a `Trajectory`.

Examples
--------
Four seconds of Kruk's bundled (synthetic) stand log, replayed with the vehicle file's gains:

>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.logs import read_log
>>> from rotortune.pipeline.reference import stand_log_path
>>> kruk = load_vehicle("kruk")
>>> path, columns = stand_log_path("kruk")
>>> rp = replay_scenario(read_log(path, columns), kruk, window=parse_window("1:5"))
>>> rp.axes, rp.plant, len(rp.time), rp.t0_s, rp.scenario.name
(('pitch',), 'stand', 1601, 1.0, 'replay of stand-pitch.csv')
>>> tr = run_replay(kruk, rp, seed=0)
>>> tr.plant, tr.stable, tr.steps
('stand-pitch', True, 1601)
>>> sim = simulated_response(tr, "pitch", len(rp.time))
>>> round(float(np.rad2deg(np.sqrt(np.mean((sim - rp.measured["pitch"]) ** 2)))), 3)  # RMSE
1.236
>>> try:
...     parse_window("8:2")
... except InputError as exc:
...     print(exc)
parameter 'window': window end 2 s is not after its start 8 s
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotortune.airframe.vehicle import Controller, Vehicle
from rotortune.core.errors import InputError
from rotortune.core.runs import sha256
from rotortune.dynamics.compile import SimOptions, options_vector
from rotortune.dynamics.layout import (
    O_ANGLE_LIM,
    O_COULOMB,
    O_FALL,
    O_INERTIA_SCALE,
    O_LAG,
    O_RISE,
    O_VISCOUS,
)
from rotortune.firmware import params_from_log
from rotortune.logs import Log
from rotortune.logs.log import AXIS_PAIRS
from rotortune.sim.channels import REFERENCE
from rotortune.sim.run import (
    compiled,
    noise_draws,
    noise_sd,
    resolve_plant,
    run_trajectory,
    stand_axis,
)
from rotortune.sim.run import compiled_gains as resolve_gains
from rotortune.sim.signals import Scenario
from rotortune.sim.trajectory import Trajectory

#: axis -> the reference channel of its setpoint, and the file unit of its table
_CHANNEL = {"roll": ("roll", "deg"), "pitch": ("pitch", "deg"), "yaw": ("yaw", "deg"),
            "vertical": ("altitude", "m")}
#: axis -> (measured channel in CHANNELS, rate channel)
_MEASURED = {"roll": ("roll_rad", "roll_rate_rad_s"), "pitch": ("pitch_rad", "pitch_rate_rad_s"),
             "yaw": ("yaw_rad", "yaw_rate_rad_s"),
             "vertical": ("altitude_m", "vertical_speed_m_s")}


@dataclass(frozen=True)
class Replay:
    """A log made ready for simulation.

    Attributes
    ----------
    scenario : Scenario
        One ``table`` signal per replayed axis: the log's setpoint resampled at the vehicle's
        loop rate, time from the window start.
    time : (n,) s from the window start, ``k / loop_rate_hz``
    setpoint, measured : dict axis -> (n,) SI (rad, m up), on `time`
    rate : dict axis -> (n,) measured rate (rad/s; vertical speed m/s, NED down) where the
        log has it
    axes : the axes replayed (setpoint and measurement both present)
    plant : "stand" or "full"
    state0 : (9,) full-plant state of the first sample [qw, qx, qy, qz, p, q, r, z, vz]
    t0_s : window start in the log's time, s
    source, sha256 : the log file and its digest
    notes : what was assumed
    terms : dict field -> (n,) a rig controller's logged terms (``pid_error_rad``,
        ``pid_integral_rad``, ``pid_derivative_rad``) where the log has them
    duty : (n, motors) the logged motor duties (``motor_N`` columns), or None
    mask : dict axis -> (n,) bool, the samples compared (the armed ones; for the vertical
        axis those whose flight mode holds altitude with a finite setpoint); absent: all
    """

    scenario: Scenario
    time: np.ndarray
    setpoint: dict
    measured: dict
    rate: dict
    axes: tuple
    plant: str
    state0: np.ndarray
    t0_s: float
    source: Path
    sha256: str
    notes: tuple = ()
    terms: dict = field(default_factory=dict)
    duty: np.ndarray | None = None
    mask: dict = field(default_factory=dict)


def parse_window(text: str | None) -> tuple[float | None, float | None] | None:
    """``"T0:T1"`` (either may be empty) as seconds; None stays None."""
    if text is None:
        return None
    a, colon, b = str(text).partition(":")
    if not colon:
        raise InputError(f"'{text}' is not T0:T1 (seconds, e.g. 2.5:8)", parameter="window")
    try:
        t0 = float(a) if a.strip() else None
        t1 = float(b) if b.strip() else None
    except ValueError:
        raise InputError(f"'{text}' is not T0:T1 (seconds, e.g. 2.5:8)",
                         parameter="window") from None
    if t0 is not None and t1 is not None and not t1 > t0:
        raise InputError(f"window end {t1:g} s is not after its start {t0:g} s",
                         parameter="window")
    return t0, t1


def _pair(log: Log, axis: str) -> tuple[str, str]:
    """(setpoint, measured) field names of an axis' angle (altitude) pair, or a clear error
    naming what is missing."""
    index = log.fields_index()
    sp, meas = AXIS_PAIRS[axis][0]
    missing = [name for name in (sp, meas) if name not in index]
    if missing:
        rate_sp, rate = AXIS_PAIRS[axis][1]
        hint = ""
        if rate_sp in index and rate in index:
            hint = (f" (it has the {axis} rate setpoint and rate, but the replay drives the "
                    "angle loop)")
        what = " and ".join(f"{'setpoint' if m == sp else 'measurement'} '{m}'" for m in missing)
        raise InputError(f"the log has no {axis} {what}{hint}; axes with setpoint and "
                         f"measurement: {', '.join(log.axes()) or 'none'}", file=log.source,
                         field=missing[0])
    if log.streams[index[sp]].n < 2 or log.streams[index[meas]].n < 2:
        raise InputError(f"the log has fewer than two {axis} samples", file=log.source)
    return sp, meas


def replay_scenario(log: Log, vehicle: Vehicle, *, plant: str = "stand",
                    axis: str | None = None,
                    window: tuple[float | None, float | None] | None = None) -> Replay:
    """The simulation scenario of a recorded log.

    Parameters
    ----------
    log : Log
        From `rotortune.logs.read_log`.
    vehicle : Vehicle
        Its ``loop_rate_hz`` sets the time base; on the stand its ``stand.axis`` the axis.
    plant : {"stand", "full"}
        The stand replays the stand's axis; the full plant every axis the log has angle
        setpoints for (roll, pitch, yaw, and altitude when it has its setpoint).
    axis : str, optional
        The axis to compare; on the stand it must be the stand's, on the full plant it must be
        in the log (the others are replayed too).
    window : (t0, t1) s, optional
        Part of the log to replay, in the log's time; either end may be None.

    Raises
    ------
    InputError
        For an empty log, a missing setpoint or measurement (naming which), a window without
        two samples.
    """
    if plant not in ("stand", "full"):
        raise InputError(f"a replay runs on the stand or the full plant, not '{plant}'",
                         parameter="plant")
    if not any(s.n for s in log.streams.values()):
        raise InputError("the log is empty: no samples in any stream", file=log.source)
    notes: list[str] = []
    axes: tuple[str, ...]
    if plant == "stand":
        axes = (stand_axis(vehicle, axis),)
    else:
        if axis is not None:
            _pair(log, axis)
        axes = tuple(a for a in ("roll", "pitch", "yaw", "vertical")
                     if a in log.axes() and log.axes()[a] == AXIS_PAIRS[a][0])
        if axis is not None and axis not in axes:
            axes = axes + (axis,)
        if not axes:
            raise InputError("the log has no angle or altitude setpoint with its measurement; "
                             "axes found (rate pairs included): "
                             f"{', '.join(log.axes()) or 'none'}",
                             file=log.source)
    pairs = {a: _pair(log, a) for a in axes}
    rate_hz = vehicle.spec.loop_rate_hz
    index = log.fields_index()
    fields = [f for a in axes for f in pairs[a]]
    extra = [f for f in index if f.startswith(("pid_", "motor_"))]
    t0, t1 = window if window is not None else (None, None)
    data = log.resample(rate_hz, t0, t1, fields=fields + extra)
    n = len(data["time_s"])
    if n < 2:
        raise InputError(f"the window holds fewer than two samples at {rate_hz:g} Hz",
                         file=log.source, parameter="window")
    start = float(data["time_s"][0])
    time = np.arange(n) / rate_hz
    setpoint, measured, rate, mask = {}, {}, {}, {}
    armed = _armed(log, start + time, notes)
    for a in list(axes):
        sp, meas = pairs[a]
        s, m = data[sp], data[meas]
        if not np.all(np.isfinite(m)):
            raise InputError(f"'{meas}' has missing (NaN) samples inside the window",
                             file=log.source, field=meas)
        hold = np.isfinite(s)
        if a == "vertical" and "altitude_hold" in index:
            hold &= log.held("altitude_hold", start + time) > 0
        if not hold.any():
            if plant == "stand" or (axis is not None and a == axis):
                raise InputError(f"'{sp}' has no usable sample inside the window (NaN, or "
                                 "no flight mode holding it)", file=log.source, field=sp)
            notes.append(f"{a}: the setpoint is NaN (or no mode holds it) all through the "
                         "window: the axis is skipped")
            axes = tuple(x for x in axes if x != a)
            continue
        if not hold.all():  # manual segments: the simulation follows the real response there
            s = np.where(hold, s, m)
            notes.append(f"{a}: compared on the {hold.mean():.0%} of the window whose "
                         "setpoint is set" + (" and whose flight mode holds altitude"
                                              if a == "vertical" else ""))
        if a == "yaw":  # headings wrap (unwrapped before resampling): align the setpoint
            s = s - 2 * np.pi * np.round((s[0] - m[0]) / (2 * np.pi))
        keep = hold & armed if armed.any() else hold
        if not keep.all():
            mask[a] = keep
        setpoint[a], measured[a] = s, m
        rate_field = AXIS_PAIRS[a][1][1]
        if rate_field in index and log.streams[index[rate_field]].n >= 2:
            rate[a] = np.interp(start + time, log.streams[index[rate_field]].time_s,
                                log.streams[index[rate_field]].fields[rate_field])
    if not axes:
        raise InputError("no axis left to replay: every setpoint is NaN in the window",
                         file=log.source)
    signals = {}
    for a in axes:
        channel, unit = _CHANNEL[a]
        values = np.rad2deg(setpoint[a]) if unit == "deg" else setpoint[a]
        signals[channel] = {"type": "table", "times_s": time.tolist(),
                            f"values_{unit}": values.tolist()}
    if plant == "full" and "vertical" not in axes:
        alt = _initial(log, "altitude_m", start)
        signals["altitude"] = {"type": "step", "amplitude_m": 0.0, "initial_m": alt}
        notes.append(f"no altitude setpoint to replay: the simulation holds {alt:.2f} m")
    scenario = Scenario.from_dict({
        "name": f"replay of {log.source.name}", "duration_s": n / rate_hz,
        "description": f"{log.source.name} from {start:.3f} s, {n} steps at {rate_hz:g} Hz",
        "signals": signals})
    state0 = _state0(log, start, measured, rate)
    terms = {f: data[f] for f in extra if f.startswith("pid_")}
    return Replay(scenario=scenario, time=time, setpoint=setpoint, measured=measured,
                  rate=rate, axes=axes, plant=plant, state0=state0, t0_s=start,
                  source=Path(log.source), sha256=sha256(log.source), notes=tuple(notes),
                  terms=terms, duty=_logged_duty(vehicle, data, extra), mask=mask)


def _armed(log: Log, t: np.ndarray, notes: list) -> np.ndarray:
    """Armed (True) at each time, from the log's ``armed`` state; all True without one.
    Disarmed stretches are warned (and left out of the comparison); a window disarmed
    throughout is compared whole, with a note."""
    if "armed" not in log.fields_index():
        return np.ones(len(t), dtype=bool)
    armed = log.held("armed", t) > 0
    if not armed.any():
        notes.append("warning: the vehicle is disarmed through the whole window (motors "
                     "idle): compared anyway, but this is no flight")
    elif not armed.all():
        notes.append(f"warning: disarmed for {(~armed).mean():.0%} of the window: those "
                     "samples are left out of the comparison")
    return armed


def _logged_duty(vehicle: Vehicle, data: dict, fields: list[str]) -> np.ndarray | None:
    """(n, motors) duties from the log's ``motor_N`` fields (PWM in µs converted by the
    vehicle's PWM range), or None without them; motors the log lacks stay at zero."""
    motors = sorted(int(f.split("_")[1]) for f in fields if f.startswith("motor_"))
    if not motors:
        return None
    n = len(data["time_s"])
    duty = np.zeros((n, max(vehicle.n_motors, motors[-1] + 1)))
    lo, hi = vehicle.spec.pwm_us.min, vehicle.spec.pwm_us.max
    for m in motors:
        v = np.nan_to_num(np.asarray(data[f"motor_{m}"], float))
        duty[:, m] = (v - lo) / (hi - lo) if np.nanmax(np.abs(v)) > 2.0 else v
    return np.clip(duty[:, :vehicle.n_motors], 0.0, 1.0)


def _initial(log: Log, name: str, t: float) -> float:
    try:
        sname, fld = log.find(name)
    except KeyError:
        return 0.0
    s = log.streams[sname]
    v = s.fields[fld]
    ok = np.isfinite(v)
    return float(np.interp(t, s.time_s[ok], v[ok])) if ok.any() else 0.0


def start_value(y: np.ndarray, k: int = 10) -> float:
    """A signal's value at its first sample from a straight line through its first `k`
    samples: one noisy sample would otherwise set the whole replay's initial state."""
    y = np.asarray(y, float)[:k]
    if len(y) < 3:
        return float(y[0])
    t = np.arange(len(y))
    _, icept = np.polyfit(t, y, 1)
    return float(icept)


def _state0(log: Log, t: float, measured: dict, rate: dict) -> np.ndarray:
    """Full-plant state at the first sample: attitude (ZYX Euler -> quaternion), body rates,
    altitude and vertical speed as the log has them (zero where it has not)."""
    from scipy.spatial.transform import Rotation

    ang = [start_value(measured[a]) if a in measured else _initial(log, f"{a}_rad", t)
           for a in ("roll", "pitch", "yaw")]
    x, y, z, w = Rotation.from_euler("ZYX", [ang[2], ang[1], ang[0]]).as_quat()
    s = np.zeros(9)
    s[0:4] = w, x, y, z
    for k, a in enumerate(("roll", "pitch", "yaw")):
        s[4 + k] = start_value(rate[a]) if a in rate else _initial(log, f"{a}_rate_rad_s", t)
    s[7] = -(start_value(measured["vertical"]) if "vertical" in measured
             else _initial(log, "altitude_m", t))
    s[8] = (start_value(rate["vertical"]) if "vertical" in rate
            else _initial(log, "vertical_speed_m_s", t))
    return s


# --------------------------------------------------------------------------- gains
def flown_gains(vehicle: Vehicle, log: Log, gains=None) -> tuple[object, tuple]:
    """The gains the vehicle flew, and a note saying where they came from.

    `gains` (a gains file, Controller or vector) wins; else the log's own parameters (a PX4
    or ArduPilot log: that firmware's structure with them, `rotortune.firmware.params_from_log`);
    else the vehicle file's controller section.
    """

    if gains is not None:
        return gains, (f"gains from {gains}" if isinstance(gains, (str, Path))
                       else "gains as given",)
    if log.parameters:
        structure, params = params_from_log(log)
        return (Controller(structure=structure, params=params),
                (f"gains from the log's {structure} parameters",))
    note = "gains from the vehicle file's controller section"
    if vehicle.spec.controller is None:
        raise InputError("no gains: the vehicle file has no controller section and the log "
                         "gives none; give --gains", file=vehicle.path, field="controller")
    return None, (note,)


# -------------------------------------------------------------------------------- runs
def replay_options(replay: Replay, options: SimOptions) -> SimOptions:
    """`options` with the divergence limit opened to the recording's own angles (a stand
    recording may swing further than the default 80 deg)."""
    from dataclasses import replace

    peak = max((float(np.max(np.abs(replay.measured[a]))) for a in replay.axes
                if a in ("roll", "pitch")), default=0.0)
    limit = min(max(options.angle_limit_rad, 1.3 * peak), np.deg2rad(179.0))
    return replace(options, angle_limit_rad=limit)


def prepare(vehicle: Vehicle, replay: Replay, gains, options: SimOptions, seed: int = 0):
    """Everything `run_replay` hands the kernel, built once (calibration edits `opt`)."""
    options = replay_options(replay, options)
    cv = compiled(vehicle)
    plant_name = resolve_plant(vehicle, replay.plant, None, replay.scenario)
    rate = vehicle.spec.loop_rate_hz
    t = replay.time
    ref = replay.scenario.reference(t)
    reference = np.ascontiguousarray(np.column_stack([ref[k] for k in REFERENCE]))
    opt = options_vector(cv, plant_name, rate, float(t[-1] + 1 / rate), options,
                         vehicle.spec.sensors.gyro_cutoff_hz)
    opt[O_ANGLE_LIM] = options.angle_limit_rad
    g = resolve_gains(vehicle, gains)
    draws = noise_draws(seed, len(t))
    sd = noise_sd(cv, plant_name, options)
    return cv, plant_name, reference, opt, g, draws, sd


def run_replay(vehicle: Vehicle, replay: Replay, gains=None, *,
               options: SimOptions = SimOptions(), seed: int = 0,
               duty: np.ndarray | None = None, opt_override: np.ndarray | None = None,
               notes: tuple = ()) -> Trajectory:
    """Simulate a replay from its recorded initial state.

    Parameters
    ----------
    duty : (n, motors), optional
        Open-loop duties (the controller and mixer bypassed), e.g. a recorded command.
    opt_override : (N_OPTIONS,), optional
        A ready options vector (calibration candidates).
    """
    cv, plant_name, reference, opt, g, draws, sd = prepare(vehicle, replay, gains, options, seed)
    return run_trajectory(vehicle, plant_name, replay.time, reference, g,
                          opt if opt_override is None else opt_override, draws, sd,
                          replay.state0, duty, scenario=replay.scenario.name, seed=seed,
                          notes=tuple(replay.notes) + tuple(notes))


def simulated_response(tr: Trajectory, axis: str, n: int) -> np.ndarray:
    """The true response of one axis (rad, or m up), padded with NaN to `n` samples where
    the run stopped early."""
    y = np.full(n, np.nan)
    v = tr.true[_MEASURED[axis][0]]
    y[: len(v)] = v
    return y


def with_calibration(options: np.ndarray, values: dict) -> np.ndarray:
    """A copy of a replay's options vector with the calibrated plant parameters of
    `values` set: ``viscous_nms_rad``, ``coulomb_nm``, ``inertia_scale`` and a finite
    ``rise_s`` with ``fall_s`` (the motor lag, switched on); the rest as they were."""
    o = options.copy()
    if "viscous_nms_rad" in values:
        o[O_VISCOUS] = values["viscous_nms_rad"]
    if "coulomb_nm" in values:
        o[O_COULOMB] = values["coulomb_nm"]
    if "inertia_scale" in values:
        o[O_INERTIA_SCALE] = values["inertia_scale"]
    if "rise_s" in values and np.isfinite(values["rise_s"]):
        o[O_LAG], o[O_RISE], o[O_FALL] = 1.0, values["rise_s"], values["fall_s"]
    return o
