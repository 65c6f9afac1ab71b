"""A lab rig's own controller on one axis: a discrete PID or a z-domain transfer function,
and how its command drives each motor's duty.

`rig_law` turns a vehicle file's ``controller`` section (structure ``pid`` or ``discrete``)
into flat arrays once; `rig_command` and `rig_duty` are the scalar laws the compiled stand
loop (`rotortune.dynamics.rig`) calls every sample. The state goes in and comes out
explicitly (`initial_state`), so a run can start where a recording's controller was.

Examples
--------
The EFREI bench's PID (positional, derivative on the error, per 20 ms sample, in degrees):

>>> from rotortune.airframe.vehicle import Controller
>>> ctl = Controller.model_validate({"structure": "pid", "pid": {
...     "sample_time_s": 0.02, "kp": 0.001, "ki": 0.018, "kd": 0.1},
...     "outputs": [{"motor": 0, "gain": 0.01}]})
>>> law = rig_law(ctl, n_motors=1)
>>> st = initial_state(law)
>>> [round(rig_command(law.law, st, np.deg2rad(e), 0.0), 6) for e in (60.0, 58.5, 56.0)]
[7.14, 2.0415, 2.947]

By hand: 0.001·60 + 0.018·60 + 0.1·(60 - 0) = 7.14; then the sum is 118.5 and the change
-1.5: 0.0585 + 2.133 - 0.15 = 2.0415; then 0.056 + 0.018·174.5 - 0.1·2.5 = 2.947.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from rotortune.airframe.vehicle import Controller

# ---- law vector
(R_KIND, R_LOOP, R_UNIT, R_FORM, R_DMEAS, R_KP, R_KI, R_KD, R_BIAS, R_ILIM, R_UMIN, R_UMAX,
 R_NB, R_NA, R_B, R_A) = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 22)
N_COEF = 8
N_LAW = R_A + N_COEF
KIND_PID, KIND_DISCRETE = 0.0, 1.0
# ---- state vector: the error sum, the last two errors, the last two measurements, the
# last command, 0 before the first sample; the transfer function's input and output histories
S_SUM, S_E1, S_E2, S_Y1, S_Y2, S_U1, S_STARTED, S_X, S_Y = 0, 1, 2, 3, 4, 5, 6, 7, 7 + N_COEF
N_RIG_STATE = 7 + 2 * N_COEF
# ---- outputs (motors, N_OUT): motor, side (0 both, 1 positive, 2 negative), offset, gain,
# min, max
O_MOTOR, O_SIDE, O_OFFSET, O_GAIN, O_MIN, O_MAX = range(6)
N_OUT = 6
_SIDES = {"both": 0.0, "positive": 1.0, "negative": 2.0}
_BIG = 1e30


@dataclass(frozen=True)
class RigLaw:
    """A rig controller as flat arrays.

    Attributes
    ----------
    law : (N_LAW,) the law (`R_*` offsets: effective gains ``gain * scale``)
    outputs : (k, N_OUT) the motors the command drives (`O_*` columns)
    loop : "angle" or "rate"
    sample_time_s : the law's period
    unit : the unit of the error the firmware computes in ("deg" or "rad")
    """

    law: np.ndarray
    outputs: np.ndarray
    loop: str
    sample_time_s: float
    unit: str


def rig_law(controller: Controller, n_motors: int) -> RigLaw:
    """The flat arrays of a ``pid`` or ``discrete`` controller section.

    Raises
    ------
    ValueError
        For another structure (the schema has refused the rest).
    """
    if controller.structure not in ("pid", "discrete"):
        raise ValueError(f"structure {controller.structure} is not a rig controller")
    law = np.zeros(N_LAW)
    section = controller.pid if controller.structure == "pid" else controller.discrete
    assert section is not None and controller.outputs is not None  # the schema's check
    law[R_LOOP] = 0.0 if section.loop == "angle" else 1.0
    law[R_UNIT] = 180.0 / math.pi if section.unit == "deg" else 1.0
    law[R_BIAS] = section.bias
    law[R_UMIN] = -_BIG if section.output_min is None else section.output_min
    law[R_UMAX] = _BIG if section.output_max is None else section.output_max
    law[R_ILIM] = _BIG
    pid = controller.pid
    if pid is not None:
        law[R_KIND] = KIND_PID
        law[R_FORM] = 0.0 if pid.form == "positional" else 1.0
        law[R_DMEAS] = 1.0 if pid.derivative == "measurement" else 0.0
        law[R_KP] = pid.kp * pid.scale.p
        law[R_KI] = pid.ki * pid.scale.i
        law[R_KD] = pid.kd * pid.scale.d
        if pid.i_limit is not None:
            law[R_ILIM] = pid.i_limit
    else:
        tf = controller.discrete
        assert tf is not None
        law[R_KIND] = KIND_DISCRETE
        a0 = tf.denominator[0]
        law[R_NB], law[R_NA] = len(tf.numerator), len(tf.denominator)
        law[R_B:R_B + len(tf.numerator)] = np.asarray(tf.numerator) / a0
        law[R_A:R_A + len(tf.denominator)] = np.asarray(tf.denominator) / a0
    out = np.zeros((len(controller.outputs), N_OUT))
    for j, o in enumerate(controller.outputs):
        if o.motor >= n_motors:
            raise ValueError(f"output drives motor {o.motor} of {n_motors}")
        out[j] = (o.motor, _SIDES[o.side], o.offset, o.gain, o.min, o.max)
    return RigLaw(law, out, section.loop, float(section.sample_time_s), section.unit)


def initial_state(rig: RigLaw, error_sum: float = 0.0, last_error: float | None = None,
                  last_command: float | None = None) -> np.ndarray:
    """The controller's state before its first sample: the running sum of the errors and
    the previous error (firmware units; None: the first sample has no previous, its change
    is the error itself, as a firmware that starts from ``erreur = 0``), the previous
    command (incremental form; default its bias)."""
    st = np.zeros(N_RIG_STATE)
    st[S_SUM] = error_sum
    if last_error is not None:
        st[S_E1] = st[S_E2] = last_error
    st[S_U1] = rig.law[R_BIAS] if last_command is None else last_command
    return st


@njit(cache=True, error_model="numpy")
def rig_command(law, st, error_rad, measured_rad):
    """One sample of the law: the command (firmware units, clipped) for the error and the
    measurement (rad or rad/s; the firmware's unit is applied here), `st` updated."""
    e = error_rad * law[R_UNIT]
    y = measured_rad * law[R_UNIT]
    if st[S_STARTED] == 0.0:  # the measurement has no past: its change starts at zero
        st[S_Y1] = st[S_Y2] = y
    if law[R_KIND] == KIND_PID:
        s = min(max(st[S_SUM] + e, -law[R_ILIM]), law[R_ILIM])
        st[S_SUM] = s
        if law[R_FORM] == 0.0:
            d = -(y - st[S_Y1]) if law[R_DMEAS] > 0.0 else e - st[S_E1]
            u = law[R_BIAS] + law[R_KP] * e + law[R_KI] * s + law[R_KD] * d
        else:             # velocity form: the change of the positional law
            if law[R_DMEAS] > 0.0:
                d2 = -(y - 2.0 * st[S_Y1] + st[S_Y2])
            else:
                d2 = e - 2.0 * st[S_E1] + st[S_E2]
            u = st[S_U1] + law[R_KP] * (e - st[S_E1]) + law[R_KI] * e + law[R_KD] * d2
    else:
        nb, na = int(law[R_NB]), int(law[R_NA])
        for j in range(N_COEF - 1, 0, -1):  # histories shift: x[0] is this sample's error
            st[S_X + j] = st[S_X + j - 1]
            st[S_Y + j] = st[S_Y + j - 1]
        st[S_X] = e
        u = 0.0
        for j in range(nb):
            u += law[R_B + j] * st[S_X + j]
        for j in range(1, na):
            u -= law[R_A + j] * st[S_Y + j]
        st[S_Y] = u  # the filter's own output, before the bias and the clip
        u += law[R_BIAS]
    u = min(max(u, law[R_UMIN]), law[R_UMAX])
    st[S_E2] = st[S_E1]
    st[S_E1] = e
    st[S_Y2] = st[S_Y1]
    st[S_Y1] = y
    st[S_U1] = u
    st[S_STARTED] = 1.0
    return u


@njit(cache=True, error_model="numpy")
def rig_duty(outputs, u, duty):
    """The duty of every motor the command drives (`duty` written; others left as they are)."""
    for j in range(outputs.shape[0]):
        side = outputs[j, O_SIDE]
        f = u if side == 0.0 else (max(u, 0.0) if side == 1.0 else max(-u, 0.0))
        d = outputs[j, O_OFFSET] + outputs[j, O_GAIN] * f
        duty[int(outputs[j, O_MOTOR])] = min(max(d, outputs[j, O_MIN]), outputs[j, O_MAX])


__all__ = ["N_LAW", "N_RIG_STATE", "RigLaw", "initial_state", "rig_command", "rig_duty",
           "rig_law"]
