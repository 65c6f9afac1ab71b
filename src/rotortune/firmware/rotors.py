"""Per-motor thrust and torque coefficients from the unit models, for firmware mixers.

PX4 and ArduPilot mix per *motor*; rotortune models per *unit* (a coaxial unit is one model of
two rotors). This module splits every unit into its motors once, for both firmware paths.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotortune.airframe.effectiveness import torque_ratio
from rotortune.airframe.vehicle import Unit, Vehicle
from rotortune.core.units import G0
from rotortune.propulsion.compiled import duty_for_thrust_line, pack

_SLOPE_STEP = 0.01  # duty step of the central differences at hover


@dataclass(frozen=True)
class Rotor:
    """One motor as a firmware sees it.

    Attributes
    ----------
    index : int
        Motor output (0-based), as in the vehicle file's ``motors``.
    unit : str
        Name of the unit it belongs to.
    position : {"single", "upper", "lower"}
    arm_m : ndarray (3,)
        Position from the centre of mass, body FRD, m.
    axis : ndarray (3,)
        Thrust direction, body FRD (unit vector).
    spin_sign : float
        +1 cw, -1 ccw (seen from above); reaction torque = spin_sign * Q * axis.
    full_thrust_n : float
        Thrust of this motor at full duty at the reference voltage (PX4's CT: T = CT u²).
    torque_ratio_m : float
        Reaction torque per thrust, Q / T >= 0, at the hover thrust (m).
    """

    index: int
    unit: str
    position: str
    arm_m: np.ndarray
    axis: np.ndarray
    spin_sign: float
    full_thrust_n: float
    torque_ratio_m: float


def reference_voltage(vehicle: Vehicle) -> float:
    """Middle of the battery range (V): where the per-motor coefficients are taken."""
    bat = vehicle.spec.battery
    return 0.5 * (bat.voltage_full_v + bat.voltage_empty_v)


def rotors(vehicle: Vehicle, voltage_v: float | None = None,
           idle: np.ndarray | None = None) -> tuple[Rotor, ...]:
    """Every motor of the vehicle with its coefficients, ordered by motor output.

    `idle` (per motor output): where each output's command range starts (PX4's
    PWM_MAIN_MINn at the motor's idle duty, duty = idle + (1 - idle) command); every motor's
    coefficient then scales with its effectiveness per unit of command at hover against its
    effectiveness per duty from zero (the motors reach their full thrust over less command
    the higher they idle). None: commands are duties (ArduPilot: one MOT_SPIN_MIN scales
    every motor alike).

    A single unit's motor: full thrust T(1, V) and Q/T at its share of the hover thrust.
    A coaxial unit's two motors: the unit's full thrust T(1, 1) split between upper and lower
    in proportion to each rotor's effectiveness at hover (dT/d du and dT/d dl at the equal
    duty d that carries the unit's hover share: the lower rotor works in the upper's wake, on
    Kruk about 8 % less effective), so the pair's total is exact at full duty and the
    firmware's allocation sees each rotor as it acts where the vehicle flies. Each rotor's
    Q/T is its torque slope over its thrust slope at d.

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> kruk = load_vehicle("kruk")
    >>> rs = rotors(kruk)  # at reference_voltage(kruk), 23.1 V
    >>> [(r.index, r.unit, r.position, r.spin_sign) for r in rs[:3]]
    [(0, 'front', 'upper', 1.0), (1, 'front', 'lower', -1.0), (2, 'front-right', 'single', -1.0)]
    >>> [round(r.full_thrust_n, 2) for r in rs]
    [18.76, 17.3, 20.04, 20.04, 18.76, 17.3, 20.04, 20.04]
    >>> [round(r.torque_ratio_m, 4) for r in rs]
    [0.0218, 0.0232, 0.0201, 0.0201, 0.0218, 0.0232, 0.0201, 0.0201]
    """
    v = reference_voltage(vehicle) if voltage_v is None else float(voltage_v)
    units = vehicle.units
    t_max = np.array([float(u.model.thrust(np.ones(u.model.n_motors), v)[0]) for u in units])
    share = vehicle.mass_kg * G0 * t_max / t_max.sum()
    out: list[Rotor] = []
    for u, t_full, t_hover in zip(units, t_max, share):
        own = tuple(0.0 for _ in u.spec.motors) if idle is None else tuple(
            float(idle[k]) for k in u.spec.motors)
        if u.kind == "single":
            ct = float(t_full)
            if any(own):  # its effectiveness per command from idle, against per duty from 0
                ct *= _hover_slopes(u, v, float(t_hover), own)[0][0] / _hover_slopes(
                    u, v, float(t_hover), (0.0,))[0][0]
            out.append(Rotor(u.spec.motors[0], u.name, "single", u.arm_m, u.axis,
                             float(u.spin_sign[0]), ct,
                             abs(torque_ratio(u, float(t_hover), v))))
        else:
            out.extend(_coaxial_rotors(u, v, float(t_hover), own))
    return tuple(sorted(out, key=lambda r: r.index))


def _hover_slopes(u: Unit, v: float, t_hover: float, idle: tuple[float, ...]):
    """(thrust, torque) slopes with each motor's command at the equal commands that carry
    `t_hover`, every command ranging from its motor's `idle` duty: central differences in
    the motor's duty times its duty per command, 1 - idle (the net torque of a coaxial unit
    along spin_sign[upper])."""
    m = u.model
    lo = np.array(idle, dtype=float)
    if m.kind == "single":
        c = duty_for_thrust_line(pack(m), t_hover, v, lo[0], 0.0, 1.0 - lo[0], 0.0)
    else:
        c = duty_for_thrust_line(pack(m), t_hover, v, lo[0], lo[1], 1.0 - lo[0], 1.0 - lo[1])
    d = lo + (1.0 - lo) * c
    h = min(_SLOPE_STEP, *d, *(1.0 - d)) or _SLOPE_STEP

    def at(k, step):
        x = d.copy()
        x[k] += step
        x = x.reshape(1, -1)
        q = float(m.torque(x, v)[0]) if "torque_nm" in m.outputs else 0.0
        return float(m.thrust(x, v)[0]), q

    thrust, torque = [], []
    for k in range(len(d)):
        (t1, q1), (t0, q0) = at(k, h), at(k, -h)
        thrust.append((1.0 - lo[k]) * (t1 - t0) / (2 * h))
        torque.append((1.0 - lo[k]) * (q1 - q0) / (2 * h))
    return thrust, torque


def _coaxial_rotors(u: Unit, v: float, t_hover: float,
                    idle: tuple[float, ...] = (0.0, 0.0)) -> list[Rotor]:
    full = float(u.model.thrust(np.ones((1, 2)), v)[0])
    # Each rotor's effectiveness at hover, per unit of its command; the pair's full thrust
    # is split by them against the pair's slopes per duty from zero (with idle 0 the split
    # sums to the full thrust; from idle it is as much smaller as the commands reach less)
    (t_u, t_l), (c_u, c_l) = _hover_slopes(u, v, t_hover, idle)
    base = _hover_slopes(u, v, t_hover, (0.0, 0.0))[0] if any(idle) else (t_u, t_l)
    total = max(base[0] + base[1], 1e-12)
    ct = (full * t_u / total, full * t_l / total)
    s_u, s_l = float(u.spin_sign[0]), float(u.spin_sign[1])
    q_u, q_l = c_u, c_l * s_u / s_l  # magnitudes along each rotor's own spin direction
    ratio = (abs(q_u) / max(t_u, 1e-9), abs(q_l) / max(t_l, 1e-9))
    return [Rotor(u.spec.motors[k], u.name, ("upper", "lower")[k], u.arm_m, u.axis,
                  float(u.spin_sign[k]), float(ct[k]), float(ratio[k])) for k in range(2)]
