"""ArduCopter's motor mixer and thrust linearisation, as the firmware computes them.

`mixer` gives the roll, pitch, yaw and throttle factor of every motor output: ArduPilot's own
factors when the geometry is one of its standard frames (with ``SERVOn_FUNCTION`` where the
motor order differs), otherwise factors from the real geometry for a scripting-matrix frame
and the Lua script that loads them. `thrust_to_actuator` is its thrust curve with battery
compensation. Formulas follow (not copied from) ArduPilot: libraries/AP_Motors/
AP_MotorsMatrix.cpp (add_motor, normalise_rpy_factors, setup_*_matrix),
AP_Motors_Thrust_Linearization.cpp (apply_thrust_curve_and_volt_scaling,
update_lift_max_from_batt_voltage).

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> frame_factors(1, 1)  # quad X: roll, pitch, yaw, throttle of motors 1..4
array([[-0.5,  0.5,  0.5,  1. ],
       [ 0.5, -0.5,  0.5,  1. ],
       [ 0.5,  0.5, -0.5,  1. ],
       [-0.5, -0.5, -0.5,  1. ]])
>>> m = mixer(load_vehicle("falcon-v5"))
>>> m.frame, m.motor_numbers, m.params["FRAME_CLASS"], m.params["SERVO2_FUNCTION"]
('octa-quad X8', (1, 3, 2, 4, 6, 8, 5, 7), 4, 35)
>>> k = mixer(load_vehicle("kruk"))  # no standard frame: the scripting matrix and its script
>>> k.params, k.factors.shape, k.script.splitlines()[3]
({'FRAME_CLASS': 15, 'FRAME_TYPE': 0}, (8, 4),
 'MotorsMatrix:add_motor_raw(0, -0.010750, 0.500000, -0.455346, 1)')
>>> out = thrust_to_actuator([0.0, 0.5, 1.0], 0.65, 25.2, 25.2, 21.0, 0.15, 0.95)
>>> out.round(4), actuator_to_thrust(out, 0.65, 25.2, 25.2, 21.0, 0.15, 0.95).round(6)
(array([0.15  , 0.6686, 0.95  ]), array([0. , 0.5, 1. ]))
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotortune.airframe.vehicle import Vehicle
from rotortune.firmware.rotors import Rotor, rotors

CW, CCW = -1.0, 1.0  # AP_MOTORS_MATRIX_YAW_FACTOR_*
SCRIPTING_MATRIX = 15

#: (FRAME_CLASS, FRAME_TYPE) -> (name, motors 1..n as (angle deg from forward, cw > 0; yaw))
FRAMES: dict[tuple[int, int], tuple[str, tuple[tuple[float, float], ...]]] = {
    (1, 1): ("quad X", ((45, CCW), (-135, CCW), (-45, CW), (135, CW))),
    (2, 1): ("hexa X", ((90, CW), (-90, CCW), (-30, CW), (150, CCW), (30, CCW), (-150, CW))),
    (4, 1): ("octa-quad X8", ((45, CCW), (-45, CW), (-135, CCW), (135, CW),
                              (-45, CCW), (45, CW), (135, CCW), (-135, CW))),
}


def normalise_rpy_factors(factors: np.ndarray) -> np.ndarray:
    """Scale roll, pitch and yaw columns to a largest magnitude of 0.5 and throttle to a
    largest value of 1 (negative throttle factors become 0), as AP_MotorsMatrix does."""
    f = np.array(factors, dtype=float, copy=True)
    for col in range(3):
        m = np.max(np.abs(f[:, col]))
        if m > 0:
            f[:, col] = 0.5 * f[:, col] / m
    t = max(0.0, float(np.max(f[:, 3])))
    if t > 0:
        f[:, 3] = np.maximum(0.0, f[:, 3] / t)
    return f


def frame_factors(frame_class: int, frame_type: int) -> np.ndarray:
    """(n, 4) factors of a standard frame by ArduPilot motor number (row k: motor k+1).

    ``add_motor(angle, yaw)`` gives roll cos(angle + 90°), pitch cos(angle), throttle 1.
    """
    _, motors = FRAMES[(frame_class, frame_type)]
    a = np.radians([m[0] for m in motors])
    raw = np.column_stack([np.cos(a + np.pi / 2), np.cos(a), [m[1] for m in motors],
                           np.ones(len(motors))])
    return normalise_rpy_factors(raw)


def geometry_factors(vehicle: Vehicle, *, voltage_v: float | None = None) -> np.ndarray:
    """(n_motors, 4) factors from the real geometry and propulsion, by motor output.

    The minimum-norm right inverse of the matrix from each motor's normalised thrust (0..1 of
    its full thrust) to [roll, pitch, yaw, collective], normalised as ArduPilot normalises:
    each demand moves the motors so that it alone changes. For a symmetric frame of equal
    motors this is ArduPilot's own table.
    """
    return normalise_rpy_factors(np.linalg.pinv(_demand_matrix(rotors(vehicle, voltage_v))))


def _demand_matrix(rs: tuple[Rotor, ...]) -> np.ndarray:
    cols = []
    for r in rs:
        moment = np.cross(r.arm_m, r.axis) + r.spin_sign * r.torque_ratio_m * r.axis
        cols.append(r.full_thrust_n * np.array([moment[0], moment[1], moment[2], -r.axis[2]]))
    return np.array(cols).T


@dataclass(frozen=True)
class ArduMixer:
    """How ArduCopter mixes this vehicle.

    Attributes
    ----------
    frame_class, frame_type : int
        ``FRAME_CLASS``/``FRAME_TYPE`` (15 and 0 for the scripting matrix).
    frame : str
        Name of the standard frame, or ``"scripting matrix"``.
    factors : ndarray (n_motors, 4)
        Roll, pitch, yaw, throttle factor per motor *output* (vehicle motor order): what the
        firmware will apply.
    geometry_factors : ndarray (n_motors, 4)
        The factors of the real geometry (equal to `factors` for the scripting matrix).
    motor_numbers : tuple of int
        ArduPilot motor number (1-based) on each output.
    params : dict
        ``FRAME_CLASS``, ``FRAME_TYPE`` and any ``SERVOn_FUNCTION`` needed.
    script : str or None
        The Lua script of a scripting-matrix frame (put in APM/scripts, ``SCR_ENABLE`` 1).
    notes : list of str
    """

    frame_class: int
    frame_type: int
    frame: str
    factors: np.ndarray
    geometry_factors: np.ndarray
    motor_numbers: tuple[int, ...]
    params: dict[str, float]
    script: str | None
    notes: list[str]


def detect_frame(vehicle: Vehicle, *, angle_tol_deg: float = 3.0, arm_tol: float = 0.05,
                 ) -> tuple[int, int, tuple[int, ...]] | None:
    """The standard frame the geometry matches: (class, type, motor number of each output).

    Matches when every thrust axis is vertical, the arms are equal (within `arm_tol`,
    relative), each motor's bearing from the centre of mass is within `angle_tol_deg` of an
    ArduPilot motor of the same spin, and the motors pair up one to one.
    """
    rs = rotors(vehicle)
    arms = np.array([np.hypot(r.arm_m[0], r.arm_m[1]) for r in rs])
    if any(abs(r.axis[2]) < 0.999 for r in rs) or arms.min() < (1 - arm_tol) * arms.max():
        return None
    bearing = [np.degrees(np.arctan2(r.arm_m[1], r.arm_m[0])) for r in rs]
    for (fc, ft), (_, motors) in FRAMES.items():
        if len(motors) != len(rs):
            continue
        used, numbers = set(), []
        for r, b in zip(rs, bearing):
            yaw = -r.spin_sign  # ccw (spin_sign -1) has yaw factor +1
            match = [k for k, (ang, y) in enumerate(motors) if k not in used and y == yaw
                     and abs((b - ang + 180) % 360 - 180) <= angle_tol_deg]
            if not match:
                break
            used.add(match[0])
            numbers.append(match[0] + 1)
        else:
            return fc, ft, tuple(numbers)
    return None


def _servo_function(motor_number: int) -> int:
    # SRV_Channel: Motor1..8 = 33..40, Motor9..12 = 82..85
    return 32 + motor_number if motor_number <= 8 else 73 + motor_number


def mixer(vehicle: Vehicle) -> ArduMixer:
    """ArduCopter's mixer for `vehicle`: standard frame if it matches, else scripting matrix."""
    geo = geometry_factors(vehicle)
    found = detect_frame(vehicle)
    notes: list[str] = []
    if found is not None:
        fc, ft, numbers = found
        std = frame_factors(fc, ft)[np.array(numbers) - 1]
        params: dict[str, float] = {"FRAME_CLASS": fc, "FRAME_TYPE": ft}
        if list(numbers) != list(range(1, len(numbers) + 1)):
            for out, k in enumerate(numbers):
                params[f"SERVO{out + 1}_FUNCTION"] = _servo_function(k)
            notes.append("motor outputs are not in ArduPilot's motor order: SERVOn_FUNCTION "
                         "maps each output to its motor")
        diff = float(np.max(np.abs(std - geo)))
        notes.append(f"standard frame {FRAMES[(fc, ft)][0]} (FRAME_CLASS {fc}, FRAME_TYPE {ft})"
                     f"; its factors differ from the real geometry's by up to {diff:.3f}")
        return ArduMixer(fc, ft, FRAMES[(fc, ft)][0], std, geo, numbers, params, None, notes)
    numbers = tuple(range(1, vehicle.n_motors + 1))
    notes.append("no standard ArduPilot frame matches the geometry: FRAME_CLASS 15 (scripting "
                 "matrix) with the geometry's factors; install the Lua script and set "
                 "SCR_ENABLE 1")
    return ArduMixer(SCRIPTING_MATRIX, 0, "scripting matrix", geo, geo, numbers,
                     {"FRAME_CLASS": SCRIPTING_MATRIX, "FRAME_TYPE": 0},
                     matrix_script(vehicle, geo), notes)


def motor_factors(vehicle: Vehicle) -> np.ndarray:
    """(n_motors, 4) roll, pitch, yaw, throttle factors ArduCopter applies, by motor output."""
    return mixer(vehicle).factors


def matrix_script(vehicle: Vehicle, factors: np.ndarray) -> str:
    """Lua script for FRAME_CLASS 15: ``MotorsMatrix:add_motor_raw`` per motor, throttle
    factors, ``MotorsMatrix:init``."""
    lines = [f"-- {vehicle.name}: motor matrix from the real geometry (written by rotortune)",
             "-- FRAME_CLASS 15 (Scripting Matrix); motor_num 0-based = output - 1",
             "-- add_motor_raw(motor_num, roll, pitch, yaw, testing_order)"]
    for i, (r, p, y, _) in enumerate(factors):
        lines.append(f"MotorsMatrix:add_motor_raw({i}, {r:.6f}, {p:.6f}, {y:.6f}, {i + 1})")
    for i, t in enumerate(factors[:, 3]):
        lines.append(f"MotorsMatrix:set_throttle_factor({i}, {t:.6f})")
    lines += [f'assert(MotorsMatrix:init({len(factors)}), "Failed to init MotorsMatrix")',
              f'motors:set_frame_string("rotortune {vehicle.name}")', ""]
    return "\n".join(lines)


def _battery_ratio(voltage, volt_max, volt_min):
    """Resting voltage over MOT_BAT_VOLT_MAX as update_lift_max_from_batt_voltage keeps it
    (the 0.5 Hz filter at steady state); 1 when compensation is off or misconfigured."""
    v = np.asarray(voltage, dtype=float)
    if volt_max <= 0 or volt_min >= volt_max:
        return np.ones_like(v)
    vmin = max(volt_min, 0.6 * volt_max)
    ratio = np.clip(v, vmin, volt_max) / volt_max
    return np.where(v < 0.25 * vmin, 1.0, ratio)


def lift_max(expo: float, voltage, volt_max: float, volt_min: float) -> np.ndarray:
    """Thrust available at full output, relative to full battery: v (1-e) + e v²."""
    v = _battery_ratio(voltage, volt_max, volt_min)
    e = float(np.clip(expo, -1.0, 1.0))
    return v * (1 - e) + e * v * v


def thrust_to_actuator(thrust, expo: float, voltage, volt_max: float, volt_min: float,
                       spin_min: float, spin_max: float) -> np.ndarray:
    """Actuator output (0..1 of MOT_PWM_MIN..MAX) for normalised thrust (0..1).

    ``spin_min + (spin_max - spin_min) * clip(r / v, 0, 1)`` with r the root of
    (1-e) r + e r² = lift_max * thrust and v the battery ratio.
    """
    t = np.clip(np.asarray(thrust, dtype=float), 0.0, 1.0)
    e = float(np.clip(expo, -1.0, 1.0))
    v = _battery_ratio(voltage, volt_max, volt_min)
    lm = lift_max(e, voltage, volt_max, volt_min)
    if e == 0.0:
        r = lm * t / v
    else:
        r = ((e - 1) + np.sqrt(np.maximum((1 - e) ** 2 + 4 * e * lm * t, 0.0))) / (2 * e) / v
    return spin_min + (spin_max - spin_min) * np.clip(r, 0.0, 1.0)


def actuator_to_thrust(actuator, expo: float, voltage, volt_max: float, volt_min: float,
                       spin_min: float, spin_max: float) -> np.ndarray:
    """Normalised thrust (0..1) of an actuator output: the inverse of `thrust_to_actuator`."""
    x = (np.asarray(actuator, dtype=float) - spin_min) / (spin_max - spin_min)
    e = float(np.clip(expo, -1.0, 1.0))
    v = _battery_ratio(voltage, volt_max, volt_min)
    lm = lift_max(e, voltage, volt_max, volt_min)
    y = x * v
    return np.clip(((1 - e) * y + e * y * y) / lm, 0.0, 1.0)
