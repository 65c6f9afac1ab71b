"""A vehicle and its controller turned into the flat arrays the compiled kernels take.

This is the one place where typed, validated parameters (pydantic vehicle, gains) become
float arrays. The layouts of the gains and option vectors are defined here by name.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rotortune.airframe.effectiveness import (
    control_effectiveness,
    effectiveness_matrix,
    operating_point,
    torque_ratio,
)
from rotortune.airframe.vehicle import Controller, Vehicle
from rotortune.control.layout import (
    F0,
    G_CUTOFF,
    G_D,
    G_FF,
    G_I,
    G_ILIM,
    G_OLIM,
    G_OUTER,
    G_P,
    LOOPS,
    N_GAIN,
    N_GAINS,
    NO_LIMIT,
)
from rotortune.control.mixer import InverseTables, build_inverse_tables
from rotortune.control.structures import firmware_gains
from rotortune.core.errors import InputError
from rotortune.core.units import G0
from rotortune.dynamics.layout import (
    N_OPTIONS,
    O_ANGLE_LIM,
    O_COULOMB,
    O_DELAY,
    O_DIST_FZ,
    O_DIST_L,
    O_DIST_M,
    O_DIST_N,
    O_DIST_T0,
    O_DT,
    O_DURATION,
    O_FAIL_MOTOR,
    O_FAIL_T0,
    O_FALL,
    O_GYRO_HZ,
    O_INERTIA_SCALE,
    O_INNER_ONLY,
    O_LAG,
    O_MASS_SCALE,
    O_PIVOT_X,
    O_PIVOT_Z,
    O_PLANT,
    O_RATE_LIM,
    O_RATE_SP_LIM,
    O_RINT,
    O_RISE,
    O_ROTOR,
    O_STAND_I,
    O_SUBSTEPS,
    O_V0,
    O_V1,
    O_VISCOUS,
    O_VMODE,
    O_VZ_SP_LIM,
    PLANTS,
    VOLTAGE_MODES,
)
from rotortune.firmware import ardupilot, px4
from rotortune.propulsion.compiled import pack


@dataclass(frozen=True)
class SimOptions:
    """How a simulation runs (everything but the vehicle, the gains and the reference).

    Attributes
    ----------
    substeps : int
        Physics sub-steps per control period (duties held between controller updates).
    motor_lag : bool
        Simulate the motors' first-order lag: `motor_lag_s` if given, else the vehicle
        file's ``motor_lag``; without either (or with False) the duty acts at once.
    motor_lag_s : (rise, fall) or None
        First-order motor/ESC time constants, seconds.
    voltage : {"constant", "sag", "linear"}
        Battery: constant at `voltage_v`; sagging with the drawn current through the
        battery's internal resistance (needs unit models with current); or discharging
        linearly from `voltage_v` to `voltage_end_v` over the run.
    voltage_v, voltage_end_v : float or None
        Open-circuit voltage (default: full battery), end voltage of a linear discharge
        (default: empty battery).
    gyro_cutoff_hz : float or None
        First-order gyro low-pass (default: the vehicle's ``sensors.gyro_cutoff_hz``).
    compute_delay : bool
        The controller acts on the previous sample's measurement (one-sample delay).
    noise : bool
        Add the vehicle's sensor noise (seeded).
    noise_scale : float
        Multiplies every noise standard deviation (e.g. 1.2 for the merged refinement).
    angle_limit_rad, rate_limit_rad_s : float
        Beyond these the run has diverged: it stops and is marked unstable.
    rate_setpoint_limit_rad_s, vertical_speed_limit_m_s : float
        Limits of the outer loops' outputs (as flight controllers have).
    rotor_inertia : bool
        Run the rotors' angular momentum where the vehicle file gives their inertia
        (`rotortune.airframe.rotor`): the reaction of a rotor speeding up or slowing down
        and the gyroscopic torque.
    rotor_scale : float
        Factor on every rotor's angular momentum (a Monte Carlo sample's draw over
        `Vehicle.rotor_momentum_range`; the robust set sets it on the options vector).
    motor_failure : (motor, time_s) or None
        From `time_s` on the motor output `motor` is dead (duty 0 whatever the mixer asks;
        the rotor spins down with the motor lag's fall time); the controller is not told.
    inner_only : bool
        Bypass the outer loops: the reference's roll, pitch, yaw channels are body-rate
        setpoints (rad/s) and its altitude channel a climb-rate setpoint (m/s, up), for
        tuning the inner loops first.
    """

    substeps: int = 4
    motor_lag: bool = True
    motor_lag_s: tuple[float, float] | None = None
    voltage: str = "constant"
    voltage_v: float | None = None
    voltage_end_v: float | None = None
    gyro_cutoff_hz: float | None = None
    compute_delay: bool = False
    noise: bool = True
    noise_scale: float = 1.0
    angle_limit_rad: float = np.deg2rad(80.0)
    rate_limit_rad_s: float = 30.0
    rate_setpoint_limit_rad_s: float = np.deg2rad(220.0)
    vertical_speed_limit_m_s: float = 3.0
    inner_only: bool = False  # the reference drives the inner loops: rates [rad/s], vz [m/s up]
    rotor_inertia: bool = True  # the rotors' spin-up reaction and gyroscopic torque (if given)
    rotor_scale: float = 1.0  # on the rotors' angular momentum (inertia x speed)
    motor_failure: tuple[int, float] | None = None  # (motor output, time [s]) it dies at


@dataclass(frozen=True)
class CompiledVehicle:
    """Flat arrays of a vehicle for the kernels (see the attribute names for units)."""

    mass_kg: float
    inertia: np.ndarray          # (3, 3)
    inertia_inv: np.ndarray      # (3, 3)
    unit_params: np.ndarray      # packed models, concatenated
    unit_offset: np.ndarray      # (units + 1,) start of each unit's packed model
    unit_motors: np.ndarray      # (units, 2) motor outputs; -1 where none
    unit_coaxial: np.ndarray     # (units,) 1 for coaxial
    unit_arm: np.ndarray         # (units, 3) from the centre of mass, FRD
    unit_axis: np.ndarray        # (units, 3)
    unit_spin: np.ndarray        # (units,) spin sign of the (upper) rotor: +1 cw, -1 ccw
    pinv: np.ndarray             # (actuators, 4) weighted pseudo-inverse of [L, M, N, T]
    act_unit: np.ndarray         # (actuators,)
    act_torque: np.ndarray       # (actuators,) 1 where the actuator is a coaxial net torque
    tables: InverseTables
    hover_thrust_n: float
    n_motors: int
    # (motors,) the idle duty (spin-min) of every motor: the cascade's mixer and PX4's output
    # range (PWM_MAIN_MINn) never go below it
    idle_duty: np.ndarray = field(default_factory=lambda: np.zeros(0))
    noise_sd: np.ndarray = field(default_factory=lambda: np.zeros(5))  # att, rate, alt, vz, acc
    battery_r_ohm: float = 0.0
    voltage_full_v: float = 0.0
    voltage_empty_v: float = 0.0
    stand: tuple | None = None   # (axis, viscous, coulomb, added_inertia, pivot (3,), scale)
    has_current: bool = True     # every unit model gives current (needed for battery sag)
    motor_lag_s: tuple | None = None  # the vehicle file's (rise, fall)
    # PX4's normalised mix (motors, 4: roll, pitch, yaw, thrust z), the control a mix output
    # delivers (4, motors), ArduPilot's roll, pitch, yaw, throttle factors (motors, 4)
    px4_mix: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    px4_alloc: np.ndarray = field(default_factory=lambda: np.zeros((4, 0)))
    ap_factors: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    # the rotors (`rotortune.airframe.rotor`): inertia about the spin axis (motors,), kg·m²
    # (0: none), speed curve coefficients (motors, 6) of `rotortune.bench.speed.BASIS`, and
    # the unit vector of each rotor's angular velocity, body FRD (motors, 3)
    rotor_inertia: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rotor_speed: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    rotor_axis: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    # (low, high) factor on the rotors' momentum over what is estimated of them
    rotor_momentum_range: tuple[float, float] = (1.0, 1.0)

    @property
    def n_units(self) -> int:
        return len(self.unit_coaxial)


def compile_vehicle(vehicle: Vehicle) -> CompiledVehicle:
    """The kernel arrays of `vehicle`: geometry, packed models, mixer and inverse tables."""
    spec = vehicle.spec
    bat = spec.battery
    v_mid = 0.5 * (bat.voltage_full_v + bat.voltage_empty_v)
    hover = operating_point(vehicle, v_mid)
    ratios = {}
    for u, h in zip(vehicle.units, hover.units):
        if u.kind == "single":
            ratios[u.name] = torque_ratio(u, max(h.thrust_n, 1e-3), v_mid)
    b = control_effectiveness(effectiveness_matrix(vehicle, ratios))
    caps = [h.max_thrust_n for h in hover.units]
    caps += [max(abs(x) for x in h.torque_range_nm) if h.torque_range_nm else 1e-3
             for h in hover.units if h.kind == "coaxial"]
    w = np.sqrt(np.maximum(caps, 1e-6))
    pinv = w[:, None] * np.linalg.pinv(b * w)
    packed = [pack(u.model) for u in vehicle.units]
    offset = np.concatenate([[0], np.cumsum([len(p) for p in packed])]).astype(np.int64)
    motors = np.full((len(vehicle.units), 2), -1, dtype=np.int64)
    for i, u in enumerate(vehicle.units):
        motors[i, : len(u.spec.motors)] = u.spec.motors
    act_unit = list(range(len(vehicle.units)))
    act_torque = [0] * len(vehicle.units)
    for i, u in enumerate(vehicle.units):
        if u.kind == "coaxial":
            act_unit.append(i)
            act_torque.append(1)
    # seven voltage levels, two below the empty battery (sag), one above the full, the empty
    # and the full on the grid: exact there, where a model's voltage rule may put a kink
    # just beyond the bench's voltages that interpolation across would smear
    step = (bat.voltage_full_v - bat.voltage_empty_v) / 3 or 0.05 * bat.voltage_full_v
    tables = build_inverse_tables(
        [u.model for u in vehicle.units],
        (bat.voltage_empty_v - 2 * step, bat.voltage_full_v + step),
        [u.spec.lower_ratio if u.kind == "coaxial" and u.spec.split == "ratio" else None
         for u in vehicle.units], [u.idle_duty for u in vehicle.units])
    n = spec.sensors.noise
    stand = None
    if spec.stand is not None:
        s = spec.stand
        stand = (s.axis, s.viscous_nms_rad, s.coulomb_nm, s.added_inertia_kgm2,
                 np.asarray(s.pivot_offset_m, float), s.noise_scale)
    inertia = vehicle.inertia
    px4_mix, px4_alloc, ap_factors = firmware_mixers(vehicle)
    rotor_speed = np.zeros((vehicle.n_motors, 6))
    rotor_axis = np.zeros((vehicle.n_motors, 3))
    for u in vehicle.units:
        for k, m in enumerate(u.spec.motors):
            if u.rotors.speed is not None:
                rotor_speed[m] = u.rotors.speed[k]
            # the rotor turns opposite to its drag reaction (spin_sign * Q * axis)
            rotor_axis[m] = -u.spin_sign[k] * u.axis
    return CompiledVehicle(
        mass_kg=vehicle.mass_kg, inertia=inertia, inertia_inv=np.linalg.inv(inertia),
        unit_params=np.concatenate(packed), unit_offset=offset, unit_motors=motors,
        unit_coaxial=np.array([u.kind == "coaxial" for u in vehicle.units], dtype=np.int64),
        unit_arm=np.array([u.arm_m for u in vehicle.units]),
        unit_axis=np.array([u.axis for u in vehicle.units]),
        unit_spin=np.array([u.spin_sign[0] for u in vehicle.units]),
        pinv=pinv, act_unit=np.array(act_unit, dtype=np.int64),
        act_torque=np.array(act_torque, dtype=np.int64), tables=tables,
        hover_thrust_n=vehicle.mass_kg * G0, n_motors=vehicle.n_motors,
        idle_duty=vehicle.idle_duty,
        noise_sd=np.array([n.attitude_rad, n.rate_rad_s, n.altitude_m, n.vertical_speed_m_s,
                           n.vertical_accel_m_s2]),
        battery_r_ohm=bat.internal_resistance_ohm, voltage_full_v=bat.voltage_full_v,
        voltage_empty_v=bat.voltage_empty_v, stand=stand,
        has_current=all("current_a" in u.model.outputs for u in vehicle.units),
        motor_lag_s=None if spec.motor_lag is None else (spec.motor_lag.rise_s,
                                                         spec.motor_lag.fall_s),
        px4_mix=px4_mix, px4_alloc=px4_alloc, ap_factors=ap_factors,
        rotor_inertia=vehicle.rotor_inertia, rotor_speed=rotor_speed, rotor_axis=rotor_axis,
        rotor_momentum_range=vehicle.rotor_momentum_range)


def firmware_mixers(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PX4's normalised mix (motors, 4) and its left inverse (4, motors), and ArduPilot's
    motor factors (motors, 4), for the vehicle's real geometry as the firmware would be set
    up for it (`rotortune.firmware`)."""

    mix = np.ascontiguousarray(px4.allocation(px4.rotor_params(vehicle)).mix[:, [0, 1, 2, 5]])
    return mix, np.linalg.pinv(mix), np.ascontiguousarray(ardupilot.motor_factors(vehicle))


def gains_vector(controller: Controller, vehicle: Vehicle | None = None) -> np.ndarray:
    """The (`N_GAINS`,) gains vector of a `Controller` (gains in any other form are resolved
    into one first: `rotortune.control.gains.resolve_controller`): the cascade's loops
    (loops not given are zero, off) or a firmware structure's parameters
    (`control.structures`; what they leave out is derived for `vehicle`, else the
    firmware's default).

    Examples
    --------
    >>> from rotortune.airframe.vehicle import Controller
    >>> g = gains_vector(Controller())  # a cascade with every loop off
    >>> g.shape, float(g[:F0].max())
    ((79,), 1e+30)
    """
    if controller.structure in ("pid", "discrete"):  # a lab rig's own law: dynamics/rig.py
        raise InputError(f"a rig controller (structure {controller.structure}) flies only its "
                         "stand, in rotortune verify; give cascade, px4 or ardupilot gains",
                         field="controller.structure")
    if controller.structure != "cascade":
        return firmware_gains(controller.structure, controller.params, vehicle)
    g = np.zeros(N_GAINS)
    g[G_ILIM:F0:N_GAIN] = NO_LIMIT
    g[G_OLIM:F0:N_GAIN] = NO_LIMIT
    for k, name in enumerate(LOOPS):
        loops = getattr(controller, name)
        if loops is None:
            continue
        outer, inner = ((loops.angle, loops.rate) if name != "vertical"
                        else (loops.altitude, loops.velocity))
        base = k * N_GAIN
        g[base + G_OUTER] = outer.p
        g[base + G_P], g[base + G_I], g[base + G_D] = inner.p, inner.i, inner.d
        g[base + G_FF] = inner.ff
        g[base + G_CUTOFF] = inner.d_cutoff_hz or 0.0
        g[base + G_ILIM] = inner.i_limit or NO_LIMIT
        g[base + G_OLIM] = inner.output_limit or NO_LIMIT
    return g


def options_vector(cv: CompiledVehicle, plant: str, loop_rate_hz: float, duration_s: float,
                   opts: SimOptions, gyro_cutoff_hz: float | None,
                   disturbance: tuple[float, float, float, float, float] | None = None,
                   ) -> np.ndarray:
    """The options vector of one run; `disturbance` a step from a time on: ``(t0_s, roll_nm,
    pitch_nm, yaw_nm, down_n)`` (body FRD moments, a body z force positive down)."""
    o = np.zeros(N_OPTIONS)
    o[O_DIST_T0] = np.inf
    if disturbance is not None:
        o[O_DIST_T0], o[O_DIST_L], o[O_DIST_M], o[O_DIST_N], o[O_DIST_FZ] = disturbance
    o[O_PLANT] = PLANTS[plant]
    o[O_DT] = 1.0 / loop_rate_hz
    o[O_SUBSTEPS] = int(opts.substeps)
    lag = opts.motor_lag_s if opts.motor_lag_s is not None else cv.motor_lag_s
    if opts.motor_lag and lag is not None:
        o[O_LAG] = 1.0
        o[O_RISE], o[O_FALL] = lag
    mode = opts.voltage
    if mode == "sag" and not cv.has_current:
        mode = "linear"  # no current to sag with: discharge linearly instead (see notes)
    o[O_VMODE] = VOLTAGE_MODES[mode]
    o[O_V0] = opts.voltage_v if opts.voltage_v is not None else cv.voltage_full_v
    o[O_V1] = opts.voltage_end_v if opts.voltage_end_v is not None else cv.voltage_empty_v
    o[O_RINT] = cv.battery_r_ohm
    cutoff = opts.gyro_cutoff_hz if opts.gyro_cutoff_hz is not None else gyro_cutoff_hz
    o[O_GYRO_HZ] = cutoff or 0.0
    o[O_DELAY] = 1.0 if opts.compute_delay else 0.0
    o[O_ANGLE_LIM] = opts.angle_limit_rad
    o[O_RATE_LIM] = opts.rate_limit_rad_s
    o[O_DURATION] = duration_s
    o[O_RATE_SP_LIM] = opts.rate_setpoint_limit_rad_s
    o[O_VZ_SP_LIM] = opts.vertical_speed_limit_m_s
    o[O_INNER_ONLY] = 1.0 if opts.inner_only else 0.0
    o[O_ROTOR] = (opts.rotor_scale if opts.rotor_inertia and np.any(cv.rotor_inertia > 0)
                  else 0.0)
    o[O_FAIL_T0], o[O_FAIL_MOTOR] = np.inf, 0.0
    if opts.motor_failure is not None:
        motor, t0 = opts.motor_failure
        if not 0 <= int(motor) < cv.n_motors:
            raise ValueError(f"motor_failure: no motor output {motor} (0..{cv.n_motors - 1})")
        o[O_FAIL_T0], o[O_FAIL_MOTOR] = float(t0), float(int(motor) + 1)
    o[O_MASS_SCALE] = 1.0      # plant variations (tuning.robust): the controller keeps the
    o[O_INERTIA_SCALE] = 1.0   # nominal hover thrust and mixer
    if plant.startswith("stand"):
        if cv.stand is None:
            raise ValueError("the vehicle file has no stand section")
        _, visc, coul, added, pivot, _ = cv.stand
        o[O_VISCOUS], o[O_COULOMB], o[O_STAND_I] = visc, coul, added
        o[O_PIVOT_X:O_PIVOT_Z + 1] = pivot
    return o
