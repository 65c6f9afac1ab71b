"""A stand recording replayed with the rig's own controller (structure ``pid`` or
``discrete``) in closed loop, or with the commands the log holds in open loop.

`RigReplay` binds once what every run needs (the plant arrays, the options, the law and the
state the recording's controller started in, the reference); `RigReplay.simulate` runs the
compiled stand loop (`rotortune.dynamics.rig.run_rig`) with changed plant parameters, the
calibration's candidates included. The log's first reading, taken with the stand at rest,
is the sensor's zero: it is removed from setpoint and measurement alike (the firmware saw
``setpoint - reading``, which is the same error).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rotortune.airframe.vehicle import Controller, Vehicle
from rotortune.control.rig import (
    R_BIAS,
    R_FORM,
    R_KD,
    R_KI,
    R_KIND,
    R_KP,
    R_UMAX,
    R_UMIN,
    RigLaw,
    initial_state,
    rig_duty,
    rig_law,
)
from rotortune.core.errors import InputError
from rotortune.core.yamlfile import validate
from rotortune.dynamics.compile import SimOptions, options_vector
from rotortune.dynamics.layout import (
    O_ANGLE_LIM,
    O_RATE_LIM,
)
from rotortune.dynamics.rig import N_REC, run_rig
from rotortune.sim.run import compiled, noise_draws, noise_sd, plant_arrays, resolve_plant
from rotortune.verify.replay import Replay, start_value, with_calibration

RIG_STRUCTURES = ("pid", "discrete")
_TERMS = ("pid_error_rad", "pid_integral_rad", "pid_derivative_rad")


def is_rig(controller: Controller | None) -> bool:
    """Whether `controller` is a lab rig's own law."""
    return controller is not None and controller.structure in RIG_STRUCTURES


def override(controller: Controller, sets: dict[str, str] | None) -> Controller:
    """`controller` with ``--set`` values: ``ki=0.002``, ``scale.d=1``, ``bias=1512``,
    ``outputs.0.gain=0.002`` (paths into its ``pid``/``discrete`` section, or ``outputs``),
    validated again.

    Examples
    --------
    >>> c = Controller.model_validate({"structure": "pid", "pid": {"sample_time_s": 0.02,
    ...     "ki": 0.018}, "outputs": [{"motor": 0, "gain": 0.01}]})
    >>> override(c, {"ki": "0.002", "outputs.0.gain": "0.02"}).pid.ki
    0.002
    """

    if not sets:
        return controller
    doc = controller.model_dump(exclude_none=True)
    for key, text in sets.items():
        path = key.split(".")
        node: Any = doc if path[0] == "outputs" else doc[controller.structure]
        value: float | str
        try:
            value = float(text)
        except ValueError:
            value = text  # a word (form: incremental): the schema checks it
        try:
            for part in path[:-1]:
                node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
            if isinstance(node, list):
                node[int(path[-1])] = value
            else:
                node[path[-1]] = value
        except (IndexError, ValueError, TypeError, AttributeError):
            raise InputError(f"'{key}' is not a field of the {controller.structure} "
                             "controller (e.g. ki, scale.d, outputs.0.gain)",
                             parameter="sets") from None
    return validate(Controller, doc, parameter="sets")


def parse_sets(items) -> dict:
    """``--set`` items ``KEY=VALUE`` (every log) or ``LOGNAME:KEY=VALUE`` (the log of that
    file name) -> {None or log name: {key: value}}.

    Examples
    --------
    >>> parse_sets(["ki=0.002", "trip.csv:scale.d=1"])
    {None: {'ki': '0.002'}, 'trip.csv': {'scale.d': '1'}}
    """
    out: dict = {}
    for item in items or ():
        key, eq, value = str(item).partition("=")
        if not eq or not key.strip() or not value.strip():
            raise InputError(f"'{item}' is not KEY=VALUE or LOG:KEY=VALUE (e.g. ki=0.002)",
                             parameter="sets")
        name, colon, key = key.rpartition(":")
        out.setdefault(name.strip() if colon else None, {})[key.strip()] = value.strip()
    return out


def sets_for(sets: dict, log_name: str) -> dict:
    """The ``--set`` values that apply to the log `log_name`: every log's, then its own."""
    return {**sets.get(None, {}), **sets.get(log_name, {})}


def sensor_zero(replay: Replay) -> tuple[Replay, float]:
    """The replay with the first reading (a straight line through the first samples, the
    stand at rest) removed from setpoint and measurement, and that reading (rad)."""
    axis = replay.axes[0]
    zero = start_value(replay.measured[axis])
    state0 = replay.state0.copy()
    state0[:4] = (1.0, 0.0, 0.0, 0.0)
    return replace(replay, measured={axis: replay.measured[axis] - zero},
                   setpoint={axis: replay.setpoint[axis] - zero},
                   terms={k: v for k, v in replay.terms.items()}, state0=state0,
                   notes=replay.notes + (f"first reading {np.rad2deg(zero):.2f} deg (the stand "
                                         "at rest) taken as the sensor's zero",)), zero


@dataclass
class RigReplay:
    """Everything a run of a rig replay needs, built once (`simulate` is called many times).

    Attributes
    ----------
    vehicle, replay, rig : the vehicle, the replay (sensor zero removed), its law
    duty : (n, motors) open-loop duties (`recorded_duty`) or None for the closed loop
    notes : what was assumed
    """

    vehicle: Vehicle
    replay: Replay
    rig: RigLaw
    duty: np.ndarray | None
    notes: tuple

    def __post_init__(self):
        v, rp = self.vehicle, self.replay
        self.cv = compiled(v)
        self.arrays = plant_arrays(self.cv)
        self.plant = resolve_plant(v, "stand", rp.axes[0], rp.scenario)
        rate = v.spec.loop_rate_hz
        opts = SimOptions(noise=False, motor_lag=True, voltage_v=v.spec.battery.voltage_full_v)
        self.opt0 = options_vector(self.cv, self.plant, rate, len(rp.time) / rate, opts,
                                   v.spec.sensors.gyro_cutoff_hz)
        # a stand turns about its pivot: only past upright (180 deg) has it left the rig
        self.opt0[O_ANGLE_LIM] = np.deg2rad(179.0)
        self.every = max(1, int(round(self.rig.sample_time_s * rate)))
        self.n = len(rp.time)
        self.reference = np.ascontiguousarray(rp.setpoint[rp.axes[0]], float)
        self.state0 = law_state(self.rig, rp)
        self.start = np.array([start_value(rp.measured[rp.axes[0]]),
                               start_value(rp.rate[rp.axes[0]]) if rp.axes[0] in rp.rate
                               else 0.0])
        self.counter = [0]

    def options_of(self, values: dict) -> np.ndarray:
        o = with_calibration(self.opt0, values)
        if values.get("unlimited"):  # a fit's candidate may swing over the top: keep going,
            o[O_ANGLE_LIM] = o[O_RATE_LIM] = 1e6  # its residual still tells which way is back
        return o

    def simulate(self, values: dict | None = None, *, noise: bool = False, seed: int = 0):
        """(rec (n, 3): true angle, rate, command; duties (n, motors); steps; stable) of one
        run with `values` (``viscous_nms_rad``, ``coulomb_nm``, ``inertia_scale``,
        ``rise_s``, ``fall_s``, ``thrust_scale``); rows after a divergence stay zero."""

        values = values or {}
        self.counter[0] += 1
        n = self.n
        rec = np.zeros((n, N_REC))
        rec_duty = np.zeros((n, self.cv.n_motors))
        draws = noise_draws(seed, n)[:, [1, 4]]  # the pitch channel's draws (roll: 0, 3)
        if self.plant == "stand-roll":
            draws = noise_draws(seed, n)[:, [0, 3]]
        sd = np.zeros(2)
        if noise:
            full = noise_sd(self.cv, self.plant, SimOptions())
            sd[:] = full[0], full[3]
        duty = np.zeros((0, self.cv.n_motors)) if self.duty is None else self.duty
        steps, stable = run_rig(self.arrays, self.rig.law, self.rig.outputs, self.state0.copy(),
                                self.every, float(values.get("thrust_scale", 1.0)),
                                self.options_of(values), self.reference,
                                np.ascontiguousarray(draws), sd, self.start.copy(),
                                np.ascontiguousarray(duty, float), rec, rec_duty)
        return rec, rec_duty, int(steps), bool(stable)


def law_state(rig: RigLaw, replay: Replay) -> np.ndarray:
    """The law's state before the replay's first sample: from the logged terms where the
    log has them (the sum before the first sample is its logged sum less its error; the
    previous error its error less its change), else the firmware's start (zero sum, no
    previous error)."""
    t = replay.terms
    if rig.law[R_KIND] != 0.0 or not all(k in t for k in _TERMS[:2]):
        return initial_state(rig)
    unit = 180.0 / math.pi if rig.unit == "deg" else 1.0
    e0, s0 = t["pid_error_rad"][0] * unit, t["pid_integral_rad"][0] * unit
    last = None
    if "pid_derivative_rad" in t:
        last = e0 - t["pid_derivative_rad"][0] * unit
    return initial_state(rig, error_sum=s0 - e0, last_error=last)


def recorded_command(rig: RigLaw, replay: Replay) -> np.ndarray:
    """The command the rig sent at every sample, from the logged terms through the law
    (positional PID: ``bias + kp·P + ki·I + kd·D``, clipped as the firmware clips it).

    Raises
    ------
    InputError
        When the log has no P, I or D terms or the law is not a positional PID.
    """
    missing = [k for k in _TERMS if k not in replay.terms]
    if missing or rig.law[R_KIND] != 0.0 or rig.law[R_FORM] != 0.0:
        raise InputError("an open-loop replay drives the motors with the log's commands: this "
                         "log has neither motor_N columns nor the positional PID's terms "
                         f"({', '.join(missing) or 'the law is not a positional pid'})",
                         file=replay.source, parameter="open_loop")
    unit = 180.0 / math.pi if rig.unit == "deg" else 1.0
    law = rig.law
    p, i, d = (replay.terms[k] * unit for k in _TERMS)
    u = law[R_BIAS] + law[R_KP] * p + law[R_KI] * i + law[R_KD] * d
    return np.clip(u, law[R_UMIN], law[R_UMAX])


def recorded_duty(rig: RigLaw, replay: Replay, n_motors: int) -> np.ndarray:
    """(n, motors) duties of an open-loop replay: the log's motor columns where it has them,
    else the recorded command (`recorded_command`) through the rig's motor map."""

    if replay.duty is not None:
        return replay.duty
    u = recorded_command(rig, replay)
    duty = np.zeros((len(u), n_motors))
    for k in range(len(u)):
        rig_duty(rig.outputs, float(u[k]), duty[k])
    return duty


def rig_replay(vehicle: Vehicle, replay: Replay, controller: Controller, *,
               open_loop: bool = False) -> RigReplay:
    """Bind a stand replay to the rig's law (closed loop) or its recorded commands."""
    if replay.plant != "stand":
        raise InputError(f"a rig controller (structure {controller.structure}) flies its stand: "
                         "replay with --plant stand", parameter="plant")
    rig = rig_law(controller, vehicle.n_motors)
    if rig.loop != "angle":
        raise InputError("a rate-loop rig controller is replayed from its angle recording "
                         "only through its angle law: give the angle loop (loop: angle)",
                         file=vehicle.path, field=f"controller.{controller.structure}.loop")
    rate = vehicle.spec.loop_rate_hz
    ratio = rig.sample_time_s * rate
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise InputError(f"the controller's sample time {rig.sample_time_s:g} s is not a whole "
                         f"number of the vehicle's control steps (loop_rate_hz {rate:g})",
                         file=vehicle.path,
                         field=f"controller.{controller.structure}.sample_time_s")
    zeroed, zero = sensor_zero(replay)
    notes = [f"the rig's own {controller.structure} controller, "
             + ("open loop: the motors driven with the recorded commands" if open_loop
                else "closed loop from the recorded setpoint")]
    duty = recorded_duty(rig, zeroed, vehicle.n_motors) if open_loop else None
    return RigReplay(vehicle, zeroed, rig, duty, tuple(notes))


__all__ = ["RigReplay", "is_rig", "law_state", "override", "parse_sets", "recorded_command",
           "recorded_duty", "rig_replay", "sensor_zero", "sets_for"]
