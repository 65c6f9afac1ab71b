"""PX4's control allocation for multirotors, as the firmware computes it, and its parameters.

`rotor_params` writes the vehicle's rotors as ``CA_ROTORn_*``; `allocation` turns such
parameters back into the effectiveness matrix and the normalised pseudo-inverse mix that PX4's
control_allocator runs; `thrust_to_command` is the ``THR_MDL_FAC`` thrust model of its output
driver and `command_to_duty` its output range, from each motor's idle (``PWM_MAIN_MINn``).
Formulas follow (not copied from) PX4-Autopilot:
src/modules/control_allocator/ActuatorEffectiveness/ActuatorEffectivenessRotors.cpp,
src/lib/control_allocation/control_allocation/ControlAllocationPseudoInverse.cpp,
src/lib/mixer_module/mixer_module.cpp (THR_MDL_FAC).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotortune.airframe.vehicle import Vehicle
from rotortune.core.errors import InputError
from rotortune.core.firmware_params import PX4_MAX_ROTORS, defaults, documented
from rotortune.firmware.rotors import rotors

FLT_EPSILON = float(np.finfo(np.float32).eps)
#: rows of PX4's effectiveness matrix and columns of its mix
AXES = ("roll", "pitch", "yaw", "thrust_x", "thrust_y", "thrust_z")


def rotor_params(vehicle: Vehicle, *, voltage_v: float | None = None) -> dict[str, float]:
    """``CA_ROTOR_COUNT`` and ``CA_ROTORn_PX/PY/PZ/AX/AY/AZ/CT/KM`` of every motor.

    Rotor n is motor output n. Positions are from the centre of mass, body FRD (a coaxial
    unit's two rotors share the unit's position: PX4 uses PZ only for tilted axes). CT is
    PX4's ``T = CT u²`` at u = 1: the motor's thrust at full duty at `voltage_v` (default the
    middle of the battery range), in N; a coaxial pair's full thrust is split by each rotor's
    effectiveness per unit of command at hover, its output ranging from its idle duty
    (PWM_MAIN_MINn). KM is torque over thrust at hover, positive for a ccw rotor (PX4's
    convention: moment = CT (p x a) - CT KM a).
    """
    rs = rotors(vehicle, voltage_v, idle=vehicle.idle_duty)  # outputs ranging from idle
    if len(rs) > PX4_MAX_ROTORS:
        raise InputError(f"{len(rs)} motors: PX4 allocates at most {PX4_MAX_ROTORS} rotors")
    out: dict[str, float] = {"CA_ROTOR_COUNT": len(rs)}
    for r in rs:
        p = f"CA_ROTOR{r.index}_"
        out.update({p + "PX": float(r.arm_m[0]), p + "PY": float(r.arm_m[1]),
                    p + "PZ": float(r.arm_m[2]), p + "AX": float(r.axis[0]),
                    p + "AY": float(r.axis[1]), p + "AZ": float(r.axis[2]),
                    p + "CT": r.full_thrust_n, p + "KM": -r.spin_sign * r.torque_ratio_m})
    return out


@dataclass(frozen=True)
class Px4Allocation:
    """PX4's allocation for one set of rotor parameters.

    Attributes
    ----------
    effectiveness : ndarray (6, n)
        Rows roll, pitch, yaw torque and thrust x, y, z (body FRD) per unit of actuator
        (normalised thrust, T = CT u²), as ActuatorEffectivenessRotors fills it.
    mix_raw : ndarray (n, 6)
        Its pseudo-inverse.
    scale : ndarray (6,)
        The normalisation: roll and pitch share one scale, yaw its own, thrust the mean
        magnitude of the non-zero thrust entries.
    mix : ndarray (n, 6)
        ``mix_raw`` with each column divided by its scale and entries below 1e-3 set to 0:
        actuator setpoints from normalised control (torque in [-1, 1], thrust z in [-1, 0]).
    """

    effectiveness: np.ndarray
    mix_raw: np.ndarray
    scale: np.ndarray
    mix: np.ndarray

    def actuators(self, control: np.ndarray) -> np.ndarray:
        """Actuator setpoints ``mix @ control`` (no trim, no desaturation)."""
        return self.mix @ np.asarray(control, dtype=float)


def effectiveness(params: dict[str, float]) -> np.ndarray:
    """The 6 x n effectiveness matrix from ``CA_ROTOR*`` (missing ones at PX4's defaults).

    Column i: moment ``CT (p x a) - CT KM a`` in rows 0-2 and thrust ``CT a`` in rows 3-5,
    with the axis a normalised; a rotor with a zero axis or zero CT has a zero column.
    """
    n = int(params.get("CA_ROTOR_COUNT", 0))
    dflt = {k: documented("px4", f"CA_ROTOR0_{k}").default for k in
            ("PX", "PY", "PZ", "AX", "AY", "AZ", "CT", "KM")}
    b = np.zeros((6, n))
    for i in range(n):
        g = {k: float(params.get(f"CA_ROTOR{i}_{k}", v)) for k, v in dflt.items()}
        axis = np.array([g["AX"], g["AY"], g["AZ"]])
        norm = np.linalg.norm(axis)
        if norm <= FLT_EPSILON or abs(g["CT"]) < FLT_EPSILON:
            continue
        axis /= norm
        pos = np.array([g["PX"], g["PY"], g["PZ"]])
        ct, km = g["CT"], g["KM"]
        b[:3, i] = ct * np.cross(pos, axis) - ct * km * axis
        b[3:, i] = ct * axis
    return b


def normalisation_scale(mix: np.ndarray) -> np.ndarray:
    """The six column scales ControlAllocationPseudoInverse computes (normalize_rpy on)."""
    scale = np.ones(6)
    rp = []
    for col in (0, 1):
        nonzero = int(np.sum(np.abs(mix[:, col]) > 1e-3))
        rp.append(np.sqrt(np.sum(mix[:, col] ** 2) / (nonzero / 2.0)) if nonzero else 1.0)
    scale[0] = scale[1] = max(rp)
    scale[2] = float(np.max(mix[:, 2])) if mix.shape[0] else 1.0  # signed max, as PX4
    scale[5] = 1.0
    for axis in (2, 1, 0):  # z first: an axis with no actuator takes the z scale
        mags = np.abs(mix[:, 3 + axis])
        nonzero = int(np.sum(mags > FLT_EPSILON))
        scale[3 + axis] = mags.sum() / nonzero if nonzero else scale[5]
    return scale


def allocation(params: dict[str, float]) -> Px4Allocation:
    """Effectiveness, pseudo-inverse and normalised mix of PX4 for these parameters.

    Examples
    --------
    A quad X with unit arms: every motor takes a quarter of the thrust, normalised to 1.

    >>> p = {"CA_ROTOR_COUNT": 4}
    >>> for i, (x, y, km) in enumerate([(1, 1, .05), (-1, -1, .05), (1, -1, -.05), (-1, 1, -.05)]):
    ...     p.update({f"CA_ROTOR{i}_PX": x, f"CA_ROTOR{i}_PY": y, f"CA_ROTOR{i}_KM": km})
    >>> allocation(p).mix[:, 5].round(3).tolist()
    [-1.0, -1.0, -1.0, -1.0]
    """
    b = effectiveness(params)
    raw = np.linalg.pinv(b)
    scale = normalisation_scale(raw)
    mix = raw.copy()
    if scale[0] > FLT_EPSILON:
        mix[:, 0] /= scale[0]
        mix[:, 1] /= scale[1]
    if scale[2] > FLT_EPSILON:
        mix[:, 2] /= scale[2]
    if scale[3] > FLT_EPSILON:
        mix[:, 3:] /= scale[3:]
    mix[np.abs(mix) < 1e-3] = 0.0
    return Px4Allocation(b, raw, scale, mix)


def thrust_to_command(fac: float, thrust) -> np.ndarray:
    """Motor command u in [0, 1] for normalised thrust t: the root of (1-f) u + f u² = t.

    Negative thrust is taken as 0 (as PX4's output driver does); f = 0 is linear.
    """
    t = np.maximum(np.asarray(thrust, dtype=float), 0.0)
    f = float(fac)
    if f <= FLT_EPSILON:
        return t
    return (-(1 - f) + np.sqrt((1 - f) ** 2 + 4 * f * t)) / (2 * f)


def command_to_duty(command, idle) -> np.ndarray:
    """Duty of a motor command u in [0, 1] on an output whose range starts at the motor's
    idle duty (``PWM_MAIN_MINn`` = pwm min + idle (pwm max - pwm min), ``PWM_MAIN_MAXn`` =
    pwm max): idle + (1 - idle) u, per motor when `idle` is an array."""
    idle = np.asarray(idle, dtype=float)
    return idle + (1.0 - idle) * np.asarray(command, dtype=float)


def command_to_thrust(fac: float, command) -> np.ndarray:
    """Normalised thrust of motor command u: t = (1-f) u + f u² (THR_MDL_FAC = f)."""
    u = np.asarray(command, dtype=float)
    return (1 - float(fac)) * u + float(fac) * u * u


def default_params() -> dict[str, float]:
    """PX4's defaults of every parameter in rotortune's table (see `params.defaults`)."""
    return defaults("px4")
