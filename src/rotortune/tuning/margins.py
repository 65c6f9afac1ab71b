"""Gain, phase and delay margins of each loop, linearised from what the kernel runs.

A loop's linear model is the kernel's own control period on deviations from hover
(`dynamics.kernel.run`, in its order): the sensors (the firmwares' gyro notches ahead of the
low-pass: PX4's static notches IMU_GYRO_NF0/NF1 and ESC-RPM notches IMU_GYRO_DNF_* at each
rotor's speed at hover, ArduPilot's harmonic notch INS_HNTCH_* at the hover throttle; the gyro
low-pass: first order for the cascade, PX4/ArduPilot's LowPassFilter2p for the firmwares; the
one-sample compute delay when enabled), the structure's law (the cascade's PID; PX4
RateControl with its Butterworth D-term filter; ArduPilot AC_PID with its target, error and D
filters FLTT, FLTE, FLTD and the feed-forward on the filtered target; ArduPilot's acceleration
loop under AC_PosControl's velocity P; the angle law's slope at zero error, ArduPilot's sqrt
controller's linear P), then the output path at hover (mixer, thrust curve, idle, battery
compensation and the battery estimate's one-period lag, the unit models at that battery
voltage: sampled by running the kernel itself, `hover_point`), the motors' first-order lag
per physics sub-step and the rigid body over the sub-steps with the duties held. The model is
made by running that period on a basis of the states (`loop_model`), so it is exact to first
order; a notch whose centre follows the rotors or the throttle is taken with its centre held
at hover.

The one element without a first-order model is the motors' lag, which rises and falls at
different rates: an oscillation goes through it as through a symmetric lag of
`equivalent_lag` (its describing function, within 1 % from 0.3 to 30 Hz), near the mean of
the two. That is the default; ``motor_lag="slower"`` takes the slower of the two instead,
which is not conservative for every margin (it lowers the plant's gain at high frequency:
inner loops' gain margins come out higher than the kernel's, outer loops' lower).

Margins are those of the loop broken at the plant input (inner: rate or climb-rate loop,
the outer loop open) or at the inner loop's setpoint (outer, the inner loop closed), and
`vehicle_margins` reports the worst over the battery (full, mid, empty) and the robust set's
plant corners (`tuning.robust`), with the corner that gives each. The requirements: GM >= 6
dB, PM >= 45 deg and a delay margin of at least two control periods plus the motors' rise
time (`delay_required`).

Examples
--------
Kruk's cascade roll loops, worst over the cautious robust set and the battery:

>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.dynamics.compile import gains_vector
>>> kruk = load_vehicle("kruk")
>>> inner, outer = vehicle_margins(kruk, gains_vector(kruk.spec.controller))["roll"]
>>> round(inner.gain_margin_db, 1), inner.gain_margin_corner
(31.8, 'light, quick, empty battery')
>>> round(inner.phase_margin_deg, 1), inner.phase_margin_corner, inner.ok
(50.0, 'lag +, mid battery', True)

The angle loop misses PM >= 45 deg where everything is slower (more inertia, slow motors,
the empty battery; with light rotors 0.02 deg lower than with a heavy airframe), and says so:

>>> round(outer.phase_margin_deg, 1), outer.corner, outer.ok
(44.0, 'light rotors, sluggish, empty battery', False)
>>> round(outer.delay_margin_s, 3), outer.delay_required_s, outer.delay_ok
(0.131, 0.065, True)
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

from rotortune.airframe.vehicle import Vehicle
from rotortune.bench.speed import speed_at
from rotortune.control.layout import (
    F0,
    F_DNF,
    F_FLTE,
    F_FLTT,
    F_GYRO_HZ,
    F_HNOTCH,
    F_HOVER,
    F_NOTCH,
    F_STRUCTURE,
    F_THR_MAX,
    F_THR_MIN,
    G_CUTOFF,
    G_D,
    G_FF,
    G_I,
    G_MID,
    G_OLIM,
    G_OUTER,
    G_P,
    LOOPS,
    N_GAIN,
    NO_LIMIT,
    STRUCTURE_ARDUPILOT,
    STRUCTURE_CASCADE,
    STRUCTURE_PX4,
)
from rotortune.core.cache import IdentityCache
from rotortune.core.units import G0
from rotortune.dynamics import kernel
from rotortune.dynamics.compile import CompiledVehicle, SimOptions
from rotortune.dynamics.kernel import N_CHANNELS, N_NOISE
from rotortune.dynamics.layout import (
    N_OPTIONS,
    O_ANGLE_LIM,
    O_DT,
    O_DURATION,
    O_INERTIA_SCALE,
    O_INNER_ONLY,
    O_MASS_SCALE,
    O_PLANT,
    O_RATE_LIM,
    O_RATE_SP_LIM,
    O_RINT,
    O_ROTOR,
    O_SUBSTEPS,
    O_V0,
    O_V1,
    O_VMODE,
    O_VZ_SP_LIM,
    PLANTS,
    VOLTAGE_MODES,
)
from rotortune.sim.run import compiled, hover_state, plant_arrays
from rotortune.tuning.robust import Perturbation, vehicle_robust_set

REQUIRED_GM_DB = 6.0
REQUIRED_PM_DEG = 45.0
#: the delay margin required: this many control periods plus `DELAY_LAG_FACTOR` times the
#: motors' rise time (the vehicle file's ``motor_lag.rise_s``)
DELAY_PERIODS = 2.0
DELAY_LAG_FACTOR = 1.0
BATTERY_LEVELS = ("full", "mid", "empty")
_N_FREQ = 400


@dataclass(frozen=True)
class Margins:
    """Gain margin (dB), phase margin (deg), delay margin (s) and crossover (Hz) of a loop.

    For margins over many plant corners (`vehicle_margins`) each is the worst of them, and
    ``gain_margin_corner`` (etc.) names the corner that gives it; ``corner`` is the one with
    the least room to its requirements (the one that decides `ok`), ``crossover_hz`` that of
    the phase margin.
    ``delay_required_s``: the delay margin the loop must have (0: none required).
    """

    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    crossover_hz: float
    corner: str = "nominal"
    delay_required_s: float = 0.0
    gain_margin_corner: str = "nominal"
    phase_margin_corner: str = "nominal"
    delay_margin_corner: str = "nominal"

    @property
    def stable(self) -> bool:
        """The loop is stable as it is (a negative gain margin: it needs less gain)."""
        return self.gain_margin_db >= 0.0

    @property
    def delay_ok(self) -> bool:
        """The delay margin is at least `delay_required_s`."""
        return self.delay_margin_s >= self.delay_required_s

    @property
    def ok(self) -> bool:
        """GM >= 6 dB, PM >= 45 deg (the defaults a cautious first flight wants) and the
        delay margin met."""
        return (self.gain_margin_db >= REQUIRED_GM_DB and self.phase_margin_deg >= REQUIRED_PM_DEG
                and self.delay_ok)

    def shortfall(self, slack: float = 0.0) -> float:
        """How far the margins fall short of the requirements raised by `slack` (a share:
        0.05 asks 5 % more of each), each relative to its own (0 when all are met; infinite
        for a loop unstable as it is)."""
        k = 1.0 + slack
        gm = max(0.0, k * REQUIRED_GM_DB - self.gain_margin_db) / REQUIRED_GM_DB
        pm = max(0.0, k * REQUIRED_PM_DEG - self.phase_margin_deg) / REQUIRED_PM_DEG
        dm = (max(0.0, k * self.delay_required_s - self.delay_margin_s) / self.delay_required_s
              if self.delay_required_s > 0 else 0.0)
        return gm + pm + dm

    def to_dict(self) -> dict:
        f = lambda v: None if not np.isfinite(v) else float(v)  # noqa: E731
        return {"gain_margin_db": f(self.gain_margin_db),
                "phase_margin_deg": f(self.phase_margin_deg),
                "delay_margin_s": f(self.delay_margin_s), "crossover_hz": f(self.crossover_hz),
                "ok": bool(self.ok), "stable": bool(self.stable),
                "delay_margin_required_s": float(self.delay_required_s),
                "delay_ok": bool(self.delay_ok), "corner": self.corner,
                "corners": {"gain_margin": self.gain_margin_corner,
                            "phase_margin": self.phase_margin_corner,
                            "delay_margin": self.delay_margin_corner}}


# ----------------------------------------------------------------------- plant corners
@dataclass(frozen=True)
class Corner:
    """One plant corner: a robust-set variation at one battery level.

    Examples
    --------
    >>> from rotortune.tuning.robust import robust_set
    >>> [c.name for c in corners(robust_set())][:4]
    ['nominal, full battery', 'nominal, mid battery', 'nominal, empty battery', \
'mass +, full battery']
    >>> len(corners(robust_set())), len(corners(robust_set("nominal")))
    (25, 3)
    """

    name: str
    battery: str = "full"         # full, mid or empty
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    lag_scale: float = 1.0
    seed: int = 0
    rotor_scale: float = 1.0      # on the rotors' angular momentum
    compute_delay: bool = False   # the one-sample compute delay, whatever the run's options

    def voltage_v(self, cv: CompiledVehicle) -> float:
        """The battery voltage of this corner."""
        return {"full": cv.voltage_full_v, "empty": cv.voltage_empty_v,
                "mid": 0.5 * (cv.voltage_full_v + cv.voltage_empty_v)}[self.battery]

    def perturbation(self) -> Perturbation:
        """The robust set's `Perturbation` of this corner (its battery full or empty; a mid
        battery is `voltage_v`'s to set)."""
        return Perturbation(self.name, self.mass_scale, self.inertia_scale,
                            "empty" if self.battery == "empty" else "full", self.lag_scale,
                            self.seed, self.rotor_scale, self.compute_delay)


def corners(perturbations: Sequence[Perturbation]) -> list[Corner]:
    """Every perturbation at every battery level (those that name the empty battery at it
    only), each physical corner once."""
    out: list[Corner] = []
    seen = set()
    for p in perturbations:
        levels = ("empty",) if p.battery == "empty" else BATTERY_LEVELS
        for level in levels:
            key = (p.mass_scale, p.inertia_scale, p.lag_scale, p.rotor_scale,
                   p.compute_delay, level)
            if key in seen:
                continue
            seen.add(key)
            name = p.name if p.battery == "empty" else f"{p.name}, {level} battery"
            out.append(Corner(name, level, p.mass_scale, p.inertia_scale, p.lag_scale, p.seed,
                              p.rotor_scale, p.compute_delay))
    return out


# ------------------------------------------------------------- the output path at hover
_PROBE_FF = 100.0  # the probe's loop outputs: feed-forward times a setpoint within its limits


def _probe_gains(gains: np.ndarray) -> np.ndarray:
    """The gains vector with every loop's output its feed-forward of the setpoint alone (P,
    I, D off, ArduPilot's target filter off and its velocity P 1): the loops' outputs are
    then what the reference says, and the kernel's own output path does the rest."""
    g = np.array(gains, dtype=float)
    for lp in range(4):
        b = lp * N_GAIN
        g[b + G_P] = g[b + G_I] = g[b + G_D] = 0.0
        g[b + G_FF] = _PROBE_FF
        g[b + G_OLIM] = NO_LIMIT
        g[F0 + F_FLTT + lp] = 0.0
    g[LOOPS.index("vertical") * N_GAIN + G_MID] = 1.0
    return g


class _Probe:
    """The kernel's output path, sampled by running it: the full plant, the inner loops
    driven by the reference (`_probe_gains`), no motor lag, `PERIODS` control periods;
    each period's wrench from the body rates and the vertical speed it leaves. The periods
    before `MEASURED` let ArduPilot's battery estimate (the current of the period before)
    settle."""

    PERIODS = 10
    MEASURED = 7

    def __init__(self, cv: CompiledVehicle, gains: np.ndarray, voltage_v: float,
                 mass_scale: float):
        self.cv, self.mass = cv, cv.mass_kg * mass_scale
        self.g = _probe_gains(gains)
        self.ardupilot = gains[F0 + F_STRUCTURE] == STRUCTURE_ARDUPILOT
        self.dt = 0.0025
        o = np.zeros(N_OPTIONS)
        o[O_PLANT], o[O_DT], o[O_SUBSTEPS] = PLANTS["full"], self.dt, 4
        o[O_VMODE], o[O_V0], o[O_V1] = VOLTAGE_MODES["constant"], voltage_v, voltage_v
        o[O_RINT] = cv.battery_r_ohm
        o[O_ANGLE_LIM], o[O_RATE_LIM] = 1.0, 1e3
        o[O_RATE_SP_LIM], o[O_VZ_SP_LIM] = 1e3, 1e3
        o[O_INNER_ONLY], o[O_MASS_SCALE], o[O_INERTIA_SCALE] = 1.0, mass_scale, 1.0
        o[O_DURATION] = self.PERIODS * self.dt
        o[O_ROTOR] = 0.0  # the wrench of the output path; the rotors' momentum apart
        self.options = o
        self.voltage_v = voltage_v
        self.arrays = plant_arrays(cv)

    def _run(self, ref: np.ndarray) -> np.ndarray:
        n, cv = len(ref), self.cv
        true = np.zeros((n, N_CHANNELS))
        self.duty = np.zeros((n, cv.n_motors))  # each period's duties, for `momentum`
        kernel.run(self.arrays, self.g, self.options, ref, np.zeros((n, N_NOISE)),
                   np.zeros(N_NOISE), hover_state(ref, True), _NO_DUTY,
                   np.zeros((n, N_CHANNELS)), true, self.duty, np.zeros((n, cv.n_units)),
                   np.zeros(n), np.zeros(n, dtype=np.int8))
        return true

    def momentum(self, period: int) -> np.ndarray:
        """The rotors' angular momentum (body FRD, N·m·s) at the duties of `period` of the
        last `wrenches` run."""
        cv, out = self.cv, np.zeros(3)
        kernel.rotor_momentum(cv.rotor_inertia, cv.rotor_speed, cv.rotor_axis,
                              self.duty[period], self.voltage_v, out)
        return out

    def wrenches(self, demand: np.ndarray) -> np.ndarray:
        """(moment x, y, z [N·m], force z [N, FRD]) of every period but the last, (P - 1, 4),
        the loops putting out ``demand[k]`` in period k, (P, 4)."""
        n = self.PERIODS
        ref = np.zeros((n, 4))
        ref[:, :3] = demand[:, :3] / _PROBE_FF
        if not self.ardupilot:  # the vertical setpoint is NED
            ref[:, 3] = -demand[:, 3] / _PROBE_FF
            true = self._run(ref)
        else:  # ArduPilot's vertical output is its velocity P times (vz - setpoint)
            vz = 0.0
            for k in range(n):
                ref[k:, 3] = demand[k, 3] / _PROBE_FF - vz
                true = self._run(ref)
                vz = true[k + 1, 7] if k + 1 < n else 0.0
        rate = np.diff(true[:, 3:6], axis=0) / self.dt
        climb = np.diff(true[:, 7]) / self.dt
        return np.column_stack([rate @ self.cv.inertia.T, (climb - G0) * self.mass])


_NO_DUTY = np.zeros((0, 0))


def _steps(structure: int, cv: CompiledVehicle) -> np.ndarray:
    """Finite-difference steps of the loops' outputs, in their units: small against hover."""
    if structure == STRUCTURE_CASCADE:
        return np.array([2e-3, 2e-3, 2e-3, 5e-3]) * cv.hover_thrust_n
    if structure == STRUCTURE_PX4:
        return np.array([2e-3, 2e-3, 2e-3, 0.02])
    return np.array([2e-3, 2e-3, 2e-3, 2e-3])


@dataclass(frozen=True)
class HoverPoint:
    """The kernel's output path at hover: the loops' outputs that hold the vehicle level with
    its weight carried, and what a change of each does.

    Attributes
    ----------
    demand : (4,) roll, pitch, yaw, vertical loop outputs at hover (the trim)
    collective : the structure's hover collective there (MPC_THR_HOVER, MOT_THST_HOVER; the
        cascade's collective thrust, N)
    jacobian : (4, 4) d(moment x, y, z [N·m], force z [N, FRD]) / d(demand) in the same
        period
    delayed : (4, 4) the same a period later (ArduPilot's battery estimate reads the
        current of the period before; zero for the others)
    feedback : what the battery estimate's own change does to it a period later (its share)
    voltage_v : float
    momentum : (3, 4) d(the rotors' angular momentum, body FRD [N·m·s]) / d(demand): its
        change is the reaction torque the body feels (zero without rotor inertia)
    rotor_hz : (motors,) each rotor's turning frequency at the hover duties (its speed
        curve; 0 where none is known): where PX4's ESC-RPM notches sit
    """

    demand: np.ndarray
    collective: float
    jacobian: np.ndarray
    delayed: np.ndarray
    feedback: float
    voltage_v: float
    momentum: np.ndarray = field(default_factory=lambda: np.zeros((3, 4)))
    rotor_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))


_HOVER_CACHE = IdentityCache(maxsize=512)  # per compiled vehicle: firmware block, battery, mass


def hover_point(cv: CompiledVehicle, gains: np.ndarray, voltage_v: float,
                mass_scale: float = 1.0) -> HoverPoint:
    """Where the vehicle (its true mass `mass_scale` times the nominal) hovers at
    `voltage_v`, and the Jacobians of the structure's output path there, both found by
    running the kernel (`_Probe`): what it runs is what is linearised.

    Examples
    --------
    PX4's chain on Kruk at full battery: less collective than MPC_THR_HOVER (set for the
    mid battery), and the roll output's torque per unit there:

    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> from rotortune.control.layout import F_HOVER
    >>> from rotortune.tuning.procedure import starting_gains
    >>> kruk = load_vehicle("kruk")
    >>> g = starting_gains(kruk, "px4")
    >>> hp = hover_point(compiled(kruk), g, 25.2)
    >>> round(hp.collective, 3), round(float(g[F0 + F_HOVER]), 3)
    (0.434, 0.507)
    >>> round(float(hp.jacobian[0, 0]), 2)  # N·m per unit of roll output
    30.31
    """
    fw = np.ascontiguousarray(gains[F0:], dtype=float)
    key = (fw.tobytes(), float(voltage_v), float(mass_scale))
    hit = _HOVER_CACHE.lookup(cv, key)
    if hit is not None:
        return hit
    structure = int(fw[F_STRUCTURE])
    probe = _Probe(cv, gains, voltage_v, mass_scale)
    target = np.array([0.0, 0.0, 0.0, -probe.mass * G0])
    steps = _steps(structure, cv)

    m = _Probe.MEASURED

    def run(d, at=None, step=None):
        seq = np.repeat(d[None, :], _Probe.PERIODS, axis=0)
        if at is not None:
            seq[at] += step
        return probe.wrenches(seq)

    def jacobians(d):
        """(same-period, next-period Jacobians, the battery estimate's own feedback) at a
        steady output `d`."""
        same, later = np.zeros((4, 4)), np.zeros((4, 4))
        after = np.zeros((4, 4))
        for a in range(4):
            e = np.zeros(4)
            e[a] = steps[a]
            same[:, a] = (run(d, m, e)[m] - run(d, m, -e)[m]) / (2 * steps[a])
            hi, lo = run(d, m - 1, e), run(d, m - 1, -e)
            later[:, a] = (hi[m] - lo[m]) / (2 * steps[a])
            after[:, a] = (hi[m + 1] - lo[m + 1]) / (2 * steps[a])
        norm = float(np.sum(later * later))
        return same, later, float(np.sum(after * later) / norm) if norm > 0 else 0.0

    demand = np.zeros(4)
    for _ in range(8):  # Newton on the steady wrench
        w = run(demand)[m]
        if np.all(np.abs(w - target) < 1e-7 * max(1.0, abs(target[3]))):
            break
        same, later, _ = jacobians(demand)
        try:
            demand = demand - np.linalg.solve(same + later, w - target)
        except np.linalg.LinAlgError:
            break
    same, later, feedback = jacobians(demand)
    if structure == STRUCTURE_CASCADE:
        collective = kernel.cascade_collective(cv.hover_thrust_n, demand[3], 1.0, True)
    elif structure == STRUCTURE_PX4:
        collective = -kernel.px4_collective(demand[3], fw[F_HOVER], 1.0, True, fw[F_THR_MIN],
                                            fw[F_THR_MAX])
    else:
        collective = fw[F_HOVER] + demand[3]
    # only ArduPilot's battery estimate acts a period later; what else the probe sees then
    # (the full plant's gyroscopic terms of the first period's rates) is ~1e-9 of it
    if structure != STRUCTURE_ARDUPILOT or not np.any(np.abs(later) > 1e-6 * np.abs(same).max()):
        later, feedback = np.zeros((4, 4)), 0.0
    momentum = np.zeros((3, 4))
    if np.any(cv.rotor_inertia > 0):
        for a in range(4):
            e = np.zeros(4)
            e[a] = steps[a]
            run(demand, m, e)
            hi = probe.momentum(m)
            run(demand, m, -e)
            momentum[:, a] = (hi - probe.momentum(m)) / (2 * steps[a])
    run(demand)  # the hover duties: each rotor's frequency there (PX4's ESC-RPM notches)
    rotor_hz = np.array([float(speed_at(c, d, voltage_v)) for c, d in
                         zip(cv.rotor_speed, probe.duty[m])]) / (2 * np.pi)
    hp = HoverPoint(demand, float(collective), same, later, feedback, float(voltage_v),
                    momentum, rotor_hz)
    _HOVER_CACHE.store(cv, key, hp)
    return hp


# ----------------------------------------------------------------- the linear loop model
@dataclass(frozen=True)
class LoopPlant:
    """What the linear model needs of the plant and the run besides the gains.

    Attributes
    ----------
    gain : the plant's acceleration per unit of the loop's output at hover: angular
        (rad/s² per unit; the output path's torque over the true inertia) or, for
        ``vertical``, the vertical acceleration (m/s², NED: down) per unit
    dt : control period [s]; substeps : physics sub-steps per period
    lag_s : the motors' first-order time constant (None: no lag)
    gyro_hz : the gyro low-pass cutoff the kernel runs (0: none)
    compute_delay : the controller acts on the previous sample
    delayed_gain, batt_feedback : the acceleration per unit of the loop's output a period
        later through ArduPilot's battery estimate (it reads the current of the period
        before), and the share of that acceleration the estimate feeds back the period after
    momentum_gain : the rate (rad/s) the rotors' reaction gives the body per unit change of
        the motors' (lagged) output: minus the rotors' angular momentum about the axis per
        unit of the loop's output, over the true inertia (0: no rotor inertia)
    throttle : ArduPilot's throttle at hover (where its harmonic notch sits in throttle
        mode); 0 for the others
    rotor_hz : each rotor's turning frequency at hover (PX4's ESC-RPM notches); empty
        where not needed
    """

    gain: float
    dt: float
    substeps: int = 4
    lag_s: float | None = None
    gyro_hz: float = 0.0
    compute_delay: bool = False
    delayed_gain: float = 0.0
    batt_feedback: float = 0.0
    momentum_gain: float = 0.0
    throttle: float = 0.0
    rotor_hz: tuple[float, ...] = ()


def _lowpass_alpha(dt: float, cutoff_hz: float) -> float:
    return dt / (dt + 1.0 / (2.0 * np.pi * cutoff_hz)) if cutoff_hz > 0.0 else 1.0


def outer_gain(gains: np.ndarray, loop: str, dt: float) -> float:
    """The slope at zero error of the loop's outer law: the angle (or altitude) P; ArduPilot's
    sqrt controller is P there too, never more than the whole error in one period."""
    p = float(gains[LOOPS.index(loop) * N_GAIN + G_OUTER])
    if loop != "vertical" and gains[F0 + F_STRUCTURE] == STRUCTURE_ARDUPILOT:
        p = min(p, 1.0 / dt)
    return p


def _state_names(structure: int, loop: str, notch_bits: int = 0,
                 esc_notches: Sequence[tuple[int, int]] = ()) -> list[str]:
    plant = ["th", "om", "a", "ab"] if loop != "vertical" else ["z", "vz", "a", "ab"]
    sensors = (["n0a", "n0b", "n1a", "n1b", "gyro", "g1", "g2", "last_th", "last_om"]
               if loop != "vertical" else ["last_alt", "last_vz"])
    if loop != "vertical" and structure == STRUCTURE_ARDUPILOT:  # harmonic notch stages
        sensors += [f"h{h}{s}" for h in range(4) if notch_bits & (1 << h) for s in "ab"]
    if loop != "vertical" and structure == STRUCTURE_PX4:  # ESC-RPM notch stages
        sensors += [f"d{m}_{h}{s}" for m, h in esc_notches for s in "ab"]
    pid = {STRUCTURE_CASCADE: ["prev_y", "integ", "dfilt"],
           STRUCTURE_PX4: ["prev_y", "integ", "bq1", "bq2"],
           STRUCTURE_ARDUPILOT: ["target", "err_f", "dfilt", "integ"]}[structure]
    return plant + sensors + pid


def _esc_rpm_notches(fw: np.ndarray, dt: float, rotor_hz) -> list:
    """PX4's ESC-RPM notches at hover, as the kernel runs them: (motor, harmonic index,
    coefficients) of each one on (its centre above IMU_GYRO_DNF_MIN and below Nyquist at
    some corner), the coefficients scalars or (corners, 1) columns as `rotor_hz` is (motors,)
    or (corners, motors); a pass-through at a corner where that one is off."""
    hz = np.asarray(rotor_hz, dtype=float)
    rows = np.atleast_2d(hz)
    out = []
    for m in range(rows.shape[1]):
        for h in range(min(int(fw[F_DNF]), 7)):
            f = rows[:, m] * (h + 1)
            on = (f > fw[F_DNF + 1]) & (f < 0.5 / dt)
            if not on.any():
                continue
            coef = np.array([kernel.notch_coefficients(dt, fi, fw[F_DNF + 2]) if o
                             else (1.0, 0.0, 0.0, 0.0, 0.0) for fi, o in zip(f, on)])
            out.append((m, h, tuple(coef[:, i:i + 1] if hz.ndim == 2 else float(coef[0, i])
                                    for i in range(5))))
    return out


def _harmonic_notches(fw: np.ndarray, dt: float, throttle) -> list:
    """ArduPilot's harmonic notch at the hover throttle, as the kernel runs it: per harmonic
    (up to 4) its coefficients (b0, b1, b2, a1, a2), each a scalar or a (corners, 1) column
    when `throttle` is one, or None where it is not notched."""
    bits = int(fw[F_HNOTCH + 4])
    a, q = kernel.ap_notch_base_shape(np.ascontiguousarray(fw, dtype=float), dt)
    thr = np.atleast_1d(np.asarray(throttle, dtype=float)).ravel()
    out: list = []
    for h in range(4):
        if not bits & (1 << h):
            out.append(None)
            continue
        rows = []
        for t in thr:
            f = kernel.ap_notch_centre(fw, t) * (h + 1)
            rows.append(kernel.ap_notch_coefficients(dt, f, a, q) if f < 0.48 / dt
                        else (1.0, 0.0, 0.0, 0.0, 0.0))
        coef = np.array(rows)
        out.append(tuple(coef[:, i:i + 1] if np.ndim(throttle) else float(coef[0, i])
                         for i in range(5)))
    return out


def _period(x: dict, w, r, gains: np.ndarray, loop: str, plant, which: str):
    """One control period of the kernel on deviations from hover, linear in the states `x`
    (name -> coefficient row), the break-point input `w` and the reference `r`: (new states,
    the break-point's return signal, the true outputs before the period). `plant`: a
    `LoopPlant`, or `_Plants` whose varying fields are (corners, 1) columns against rows
    (corners, m): every corner in one pass."""
    fw = gains[F0:]
    structure = int(fw[F_STRUCTURE])
    b = LOOPS.index(loop) * N_GAIN
    g = gains[b:b + N_GAIN]
    dt = plant.dt
    new = {}
    attitude = loop != "vertical"
    # ------------------------------------------------------------------ sensors
    if attitude:
        true = {"th": x["th"], "om": x["om"]}
        raw = x["om"]
        for j in range(2):  # PX4's static notches (IMU_GYRO_NF0/NF1), ahead of the low-pass
            centre, width = fw[F_NOTCH + 2 * j], fw[F_NOTCH + 2 * j + 1]
            nb0, nb1, nb2, na1, na2 = kernel.notch_coefficients(dt, centre, width)
            if structure != STRUCTURE_CASCADE and centre > 0 and width > 0 and centre < 0.5 / dt:
                za, zb = x[f"n{j}a"], x[f"n{j}b"]
                d0 = raw - za * na1 - zb * na2
                raw = d0 * nb0 + za * nb1 + zb * nb2
                new[f"n{j}a"], new[f"n{j}b"] = d0, za
        if structure == STRUCTURE_PX4 and fw[F_DNF] > 0.0:  # the ESC-RPM notches
            for m, h, coef in _esc_rpm_notches(fw, dt, plant.rotor_hz):
                nb0, nb1, nb2, na1, na2 = coef
                za, zb = x[f"d{m}_{h}a"], x[f"d{m}_{h}b"]
                d0 = raw - za * na1 - zb * na2
                raw = d0 * nb0 + za * nb1 + zb * nb2
                new[f"d{m}_{h}a"], new[f"d{m}_{h}b"] = d0, za
        if structure == STRUCTURE_ARDUPILOT and fw[F_HNOTCH] > 0.0:  # the harmonic notch
            for h, coef in enumerate(_harmonic_notches(fw, dt, plant.throttle)):
                if coef is None:
                    continue
                nb0, nb1, nb2, na1, na2 = coef
                za, zb = x[f"h{h}a"], x[f"h{h}b"]
                d0 = raw - za * na1 - zb * na2
                raw = d0 * nb0 + za * nb1 + zb * nb2
                new[f"h{h}a"], new[f"h{h}b"] = d0, za
        if structure != STRUCTURE_CASCADE and plant.gyro_hz > 0.0:  # LowPassFilter2p
            b0, b1, b2, a1, a2 = kernel.butterworth2_coefficients(dt, plant.gyro_hz)
            d0 = raw - x["g1"] * a1 - x["g2"] * a2
            rate = d0 * b0 + x["g1"] * b1 + x["g2"] * b2
            new["g1"], new["g2"] = d0, x["g1"]
        else:
            rate = x["gyro"] + _lowpass_alpha(dt, plant.gyro_hz) * (raw - x["gyro"])
            new["gyro"] = rate
        meas = {"th": x["th"], "om": rate}
    else:
        true = {"alt": -x["z"], "vz": x["vz"]}
        meas = dict(true)
    for k, v in meas.items():
        new["last_" + k] = v
    use = {k: x["last_" + k] for k in meas} if plant.compute_delay else meas
    # ArduPilot's accelerometer (up) and battery estimate: the last sub-step's force and
    # current (the latter's effect in acceleration units, commanded through the motors)
    acc_meas = -(plant.gain * x["a"] + x["ab"])
    batt = plant.delayed_gain * x["a"] + plant.batt_feedback * x["ab"]
    # --------------------------------------------------------------- controller
    k_outer = outer_gain(gains, loop, dt)
    if attitude:
        sp_out = k_outer * (r - use["th"])
        y = use["om"]
        sp = r if which == "inner" else sp_out
    else:
        sp_out = -k_outer * (r - use["alt"])
        y = use["vz"]
        sp = -r if which == "inner" else sp_out  # the inner loop's reference: climb rate, up
    if which == "outer":
        sp = w
    if not attitude and structure == STRUCTURE_ARDUPILOT:  # velocity P -> acceleration target
        sp = g[G_MID] * (y - sp)
        y = acc_meas
    if structure == STRUCTURE_ARDUPILOT:  # AC_PID: filtered target and error, D on the error
        last_err = x["err_f"]
        target = x["target"] + _lowpass_alpha(dt, fw[F_FLTT + LOOPS.index(loop)]) * (
            sp - x["target"])
        err_f = x["err_f"] + _lowpass_alpha(dt, fw[F_FLTE + LOOPS.index(loop)]) * (
            target - y - x["err_f"])
        dfilt = x["dfilt"] + _lowpass_alpha(dt, g[G_CUTOFF]) * ((err_f - last_err) / dt
                                                                - x["dfilt"])
        integ = x["integ"] + g[G_I] * err_f * dt
        u = g[G_P] * err_f + integ + g[G_D] * dfilt + g[G_FF] * target
        new.update(target=target, err_f=err_f, dfilt=dfilt, integ=integ)
    else:               # D on the measurement
        err = sp - y
        rate_dot = -(y - x["prev_y"]) / dt
        new["prev_y"] = y
        if structure == STRUCTURE_PX4:  # RateControl: output first, then the integrator
            b0, b1, b2, a1, a2 = kernel.butterworth2_coefficients(dt, g[G_CUTOFF])
            d0 = rate_dot - x["bq1"] * a1 - x["bq2"] * a2
            dterm = d0 * b0 + x["bq1"] * b1 + x["bq2"] * b2
            new["bq1"], new["bq2"] = d0, x["bq1"]
            u = g[G_P] * err + x["integ"] + g[G_D] * dterm + g[G_FF] * sp
            new["integ"] = x["integ"] + g[G_I] * err * dt
        else:
            integ = x["integ"] + g[G_I] * err * dt
            dfilt = x["dfilt"] + _lowpass_alpha(dt, g[G_CUTOFF]) * (rate_dot - x["dfilt"])
            u = g[G_P] * err + integ + g[G_D] * dfilt + g[G_FF] * sp
            new.update(integ=integ, dfilt=dfilt)
    if which == "inner":
        ret, command = u, w
    elif which == "outer":
        ret, command = sp_out, u
    else:
        ret, command = u, u
    # ------------------------------------------------------------------ physics
    h = dt / plant.substeps
    k_lag = 1.0 - np.exp(-h / plant.lag_s) if plant.lag_s is not None else 1.0
    a, ab = x["a"], x["ab"]  # the motors' lag on what the output and the ratio command
    pos, vel = (x["th"], x["om"]) if attitude else (x["z"], x["vz"])
    for _ in range(plant.substeps):
        change = k_lag * (command - a)
        a = a + change
        ab = ab + k_lag * (batt - ab)
        # the output path's torque, and the rotors' reaction to their change of speed
        acc = plant.gain * a + ab + plant.momentum_gain * change / h
        pos, vel = pos + h * vel + 0.5 * h * h * acc, vel + h * acc
    new["a"], new["ab"] = a, ab
    if attitude:
        new["th"], new["om"] = pos, vel
    else:
        new["z"], new["vz"] = pos, vel
    return new, ret, true


@dataclass(frozen=True)
class LoopModel:
    """A loop's linear discrete model, broken at its break point (or closed).

    ``x+ = A x + B [w, r]``, ``[ret, outputs] = C x + D [w, r]``: `w` the break point's input
    (the plant input for ``inner``, the inner loop's setpoint for ``outer``), `r` the
    reference (the rate or climb rate for ``inner``, the angle or altitude otherwise), `ret`
    what the controller puts out at the break point; the loop gain is ``-ret / w``. Outputs
    after `ret`: the true angle and rate (altitude and vertical speed, NED) the period starts
    from. ``states``: the state names.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    dt: float
    states: tuple[str, ...]
    which: str

    def closed(self) -> LoopModel:
        """The loop closed at its break point (w = ret): input r only."""
        if abs(self.d[0, 0]) > 1e-12:
            raise ValueError("the break point feeds through: the loop cannot be closed")
        a = self.a + np.outer(self.b[:, 0], self.c[0])
        b = self.b[:, 1:] + self.b[:, :1] * self.d[0, 1]
        c = self.c + np.outer(self.d[:, 0], self.c[0])
        d = self.d[:, 1:] + self.d[:, :1] * self.d[0, 1]
        return LoopModel(a, b, c, d, self.dt, self.states, "closed")

    @cached_property
    def poles(self) -> tuple[np.ndarray, np.ndarray]:
        """(open-loop poles: eig A, closed-loop poles: eig of A + B_w C_ret) of the loop."""
        if abs(self.d[0, 0]) > 1e-12:
            raise ValueError("the break point feeds through: no loop gain")
        closed = self.a + np.outer(self.b[:, 0], self.c[0])
        return np.linalg.eigvals(self.a), np.linalg.eigvals(closed)

    def loop_gain(self, w_rad_s: np.ndarray) -> np.ndarray:
        """L(e^{jwT}) = -ret / w at the frequencies `w_rad_s`.

        By the matrix determinant lemma ``1 + L(z) = det(z - A - B C) / det(z - A)``: the
        ratio of the closed-loop to the open-loop characteristic polynomials, evaluated
        as a product over the poles (no solve per frequency).
        """
        z = np.exp(1j * np.atleast_1d(np.asarray(w_rad_s, dtype=float)) * self.dt)
        open_, closed = self.poles
        if len(open_) == 0:
            return np.zeros(z.shape, dtype=complex)
        return np.prod((z[:, None] - closed) / (z[:, None] - open_), axis=1) - 1.0


@dataclass(frozen=True)
class _Plants:
    """Many `LoopPlant` of one run at once: what varies between corners as (corners, 1)."""

    gain: np.ndarray
    dt: float
    substeps: int
    lag_s: np.ndarray | None
    gyro_hz: float
    compute_delay: bool
    delayed_gain: np.ndarray
    batt_feedback: np.ndarray
    momentum_gain: np.ndarray
    throttle: np.ndarray
    rotor_hz: np.ndarray

    @classmethod
    def of(cls, plants: Sequence[LoopPlant]) -> _Plants:
        p0 = plants[0]
        for p in plants:
            if (p.dt, p.substeps, p.gyro_hz, p.compute_delay, p.lag_s is None) != (
                    p0.dt, p0.substeps, p0.gyro_hz, p0.compute_delay, p0.lag_s is None):
                raise ValueError("plants of different runs: give them one at a time")

        def col(name):
            return np.array([[float(getattr(p, name))] for p in plants])

        return cls(col("gain"), p0.dt, p0.substeps, None if p0.lag_s is None else col("lag_s"),
                   p0.gyro_hz, p0.compute_delay, col("delayed_gain"), col("batt_feedback"),
                   col("momentum_gain"), col("throttle"),
                   np.array([list(p.rotor_hz) for p in plants], dtype=float).reshape(
                       len(plants), -1))


def _models(gains: np.ndarray, loop: str, plants: _Plants, which: str, reduce: bool):
    """(A, B, C, D) stacked over the corners, (c, n, n) ..., and the state names kept."""
    structure = int(gains[F0 + F_STRUCTURE])
    esc = ([(m, h) for m, h, _ in _esc_rpm_notches(gains[F0:], plants.dt, plants.rotor_hz)]
           if gains[F0 + F_DNF] > 0 and plants.rotor_hz.size else [])
    names = _state_names(structure, loop, int(gains[F0 + F_HNOTCH + 4])
                         if gains[F0 + F_HNOTCH] > 0 else 0, esc)
    n, c = len(names), len(plants.gain)
    basis = np.broadcast_to(np.eye(n, n + 2), (c, n, n + 2))
    x = {k: basis[:, i] for i, k in enumerate(names)}
    w = np.broadcast_to(np.eye(n + 2)[n], (c, n + 2))
    r = np.broadcast_to(np.eye(n + 2)[n + 1], (c, n + 2))
    new, ret, true = _period(x, w, r, gains, loop, plants, which)
    zero = np.zeros((c, n + 2))
    rows = np.stack([np.broadcast_to(new.get(k, zero), (c, n + 2)) for k in names], axis=1)
    outs = np.stack([np.broadcast_to(v, (c, n + 2)) for v in [ret, *true.values()]], axis=1)
    a, b, cc, d = rows[:, :, :n], rows[:, :, n:], outs[:, :, :n], outs[:, :, n:]
    if not reduce:
        return a, b, cc, d, tuple(names)
    # only the states the break point's input reaches and its return signal sees (the others
    # are structurally apart from the loop: an unused filter, an integrator without gain, the
    # angle of a rate loop)
    step = ((np.abs(a).max(axis=0) > 0) | np.eye(n, dtype=bool)).astype(np.int64)
    for _ in range(int(np.ceil(np.log2(max(n, 2))))):  # paths of any length
        step = np.minimum(step @ step, 1)
    reach = (step @ (np.abs(b[:, :, 0]).max(axis=0) > 0)) > 0
    seen = ((np.abs(cc[:, 0]).max(axis=0) > 0) @ step) > 0
    keep = np.flatnonzero(reach & seen)
    return (a[:, keep][:, :, keep], b[:, keep], cc[:, :, keep], d,
            tuple(names[i] for i in keep))


def loop_model(gains: np.ndarray, loop: str, plant: LoopPlant, which: str = "inner", *,
               reduce: bool = True) -> LoopModel:
    """The linear model of one loop (`_period` run on a basis of its states).

    Parameters
    ----------
    gains : (N_GAINS,) gains vector; loop : roll, pitch, yaw or vertical
    plant : LoopPlant
    which : "inner" (broken at the plant input, the outer loop open: the kernel's
        ``inner_only``) or "outer" (broken at the inner loop's setpoint)
    reduce : keep only the states of the loop (`False`: every state, for simulation)

    Examples
    --------
    A P rate loop on a bare inertia: L(z) = k / (z - 1), k = P T / I.

    >>> from rotortune.control.layout import N_GAINS
    >>> g = np.zeros(N_GAINS)
    >>> g[G_P] = 4.0
    >>> m = loop_model(g, "roll", LoopPlant(gain=1 / 0.31, dt=1 / 400))
    >>> m.states, complex(m.loop_gain(np.array([100.0]))[0] * (np.exp(0.25j) - 1)).real
    (('om',), 0.03225806451612...)
    """
    a, b, c, d, kept = _models(gains, loop, _Plants.of([plant]), which, reduce)
    return LoopModel(a[0], b[0], c[0], d[0], plant.dt, kept, which)


# ------------------------------------------------------------------------ the margins
def _loop_gains(open_: np.ndarray, closed: np.ndarray, w: np.ndarray, dt: float
                ) -> np.ndarray:
    """L(e^jwT) of loops by their poles (`LoopModel.loop_gain`): `open_`, `closed` (k, n),
    `w` (k, p) -> (k, p)."""
    z = np.exp(1j * w * dt)[:, :, None]
    return np.prod((z - closed[:, None, :]) / (z - open_[:, None, :]), axis=2) - 1.0


def _margins_of(a: np.ndarray, b: np.ndarray, c: np.ndarray, dt: float,
                rounds: int = 3, points: int = 16) -> list[Margins]:
    """Margins of loops stacked over corners ((k, n, n), (k, n, 2), (k, 3, n)), from their
    frequency responses up to Nyquist (see `_margins`). Where the response crosses the
    negative real axis or the unit circle is found for every corner at once: each round
    evaluates `points` inside every bracket and keeps the sub-bracket with the change;
    linear interpolation in the last."""
    k, n = a.shape[0], a.shape[1]
    bw, cr = b[:, :, 0], c[:, 0, :]
    closed_a = a + bw[:, :, None] * cr[:, None, :]
    open_ = np.linalg.eigvals(a) if n else np.zeros((k, 0))
    closed = np.linalg.eigvals(closed_a) if n else np.zeros((k, 0))
    nyq = np.pi / dt
    w = np.r_[np.logspace(-2, np.log10(nyq), _N_FREQ)[:-1], nyq]
    h = _loop_gains(open_, closed, np.broadcast_to(w, (k, len(w))), dt)
    logm = np.log(np.maximum(np.abs(h), 1e-300))
    real = ((np.sign(h.imag[:, :-1]) * np.sign(h.imag[:, 1:]) < 0)
            & ((h.real[:, :-1] < 0) | (h.real[:, 1:] < 0)))
    unit = np.sign(logm[:, :-1]) * np.sign(logm[:, 1:]) < 0
    ci, wi, phase = [], [], []
    for flags, is_phase in ((real, True), (unit, False)):
        rows, cols = np.nonzero(flags)
        ci.append(rows)
        wi.append(cols)
        phase.append(np.full(len(rows), is_phase))
    corner, i, phase_ = np.concatenate(ci), np.concatenate(wi), np.concatenate(phase)
    lo, hi = w[i], w[i + 1]
    t = np.linspace(0.0, 1.0, points + 1)
    idx = np.arange(len(lo))
    for _ in range(rounds if len(lo) else 0):
        grid = lo[:, None] + (hi - lo)[:, None] * t
        hg = _loop_gains(open_[corner], closed[corner], grid, dt)
        v = np.where(phase_[:, None], hg.imag, np.log(np.maximum(np.abs(hg), 1e-300)))
        j = np.argmax(np.sign(v[:, :-1]) * np.sign(v[:, 1:]) <= 0, axis=1)
        lo, hi = grid[idx, j], grid[idx, j + 1]
        flo, fhi = v[idx, j], v[idx, j + 1]
    if len(lo):
        with np.errstate(all="ignore"):
            x = lo - flo * (hi - lo) / (fhi - flo)
        x = np.where(np.isfinite(x), np.clip(x, lo, hi), 0.5 * (lo + hi))
        hx = _loop_gains(open_[corner], closed[corner], x[:, None], dt)[:, 0]
    else:
        x, hx = lo, np.zeros(0, dtype=complex)
    out = []
    for q in range(k):
        mine = corner == q
        re = hx[mine & phase_].real
        # gains at which k L(e^jwT) = -1: where the closed loop's stability changes
        crossing = list(-1.0 / re[re < 0.0])
        end = h[q, -1]
        if abs(end.imag) <= 1e-9 * max(1.0, abs(end)) and end.real < 0.0:
            crossing.append(-1.0 / end.real)
        if n and np.max(np.abs(closed[q])) >= 1.0 - 1e-12:  # unstable as it is
            below = sorted((g for g in crossing if g < 1.0), reverse=True)
            k_ok = next((g for g in below if np.max(np.abs(np.linalg.eigvals(
                a[q] + g * (1.0 - 1e-6) * np.outer(bw[q], cr[q])))) < 1.0 - 1e-12), 0.0)
            out.append(Margins(20 * np.log10(k_ok) if k_ok > 0 else -np.inf, -np.inf, 0.0,
                               0.0))
            continue
        gm = min((g for g in crossing if g > 1.0), default=np.inf)
        gm_db = 20 * np.log10(gm) if np.isfinite(gm) else np.inf
        wc, hc = x[mine & ~phase_], hx[mine & ~phase_]
        if len(wc) == 0:
            out.append(Margins(float(gm_db), np.inf, np.inf, 0.0))
            continue
        lag = (np.pi + np.angle(hc)) % (2 * np.pi)  # the phase still to go to -1
        pm_all = np.rad2deg(np.where(lag <= np.pi, lag, lag - 2 * np.pi))
        j = int(np.argmin(pm_all))
        out.append(Margins(float(gm_db), float(pm_all[j]), float(np.min(lag / wc)),
                           float(wc[j] / (2 * np.pi))))
    return out


def _margins(model: LoopModel) -> Margins:
    """Margins of a discrete SISO loop gain, from its frequency response up to Nyquist.

    Gain margin: the smallest gain increase that puts a closed-loop pole on the unit circle
    (where the loop gain crosses the negative real axis between -1 and 0, Nyquist included);
    phase margin: the smallest over the gain crossovers, delay margin: the smallest delay
    that turns one of them into -1 (phase margin / crossover frequency, taken over every
    crossover). A loop whose closed loop is unstable as it is gets the gain reduction that
    makes it stable as a negative gain margin (-inf dB when none does), no phase margin
    (-inf) and no delay margin (0).
    """
    if abs(model.d[0, 0]) > 1e-12:
        raise ValueError("the break point feeds through: no loop gain to take margins of")
    return _margins_of(model.a[None], model.b[None], model.c[None], model.dt)[0]


def _gyro_hz(gains: np.ndarray, options_gyro_hz: float | None) -> float:
    """The gyro cutoff the kernel runs: the firmware's parameter, else the run's option."""
    if gains[F0 + F_STRUCTURE] != STRUCTURE_CASCADE and gains[F0 + F_GYRO_HZ] > 0:
        return float(gains[F0 + F_GYRO_HZ])
    return float(options_gyro_hz or 0.0)


def loop_margins(scale: float, gains: np.ndarray, loop: str, *, dt: float,
                 lag_s: float | None = None, gyro_cutoff_hz: float | None = None,
                 compute_delay: bool = False, which: str = "both", substeps: int = 4,
                 delay_required_s: float = 0.0):
    """(inner, outer) margins of one loop of a gains vector on one plant.

    Parameters
    ----------
    scale : the axis' inertia (kg·m²) or, for ``vertical``, the mass (kg), as the loop's
        output sees them (divided by what one unit of output does at hover)
    gains : (N_GAINS,) gains vector; loop : roll, pitch, yaw or vertical
    dt : control period; lag_s : motor time constant; gyro_cutoff_hz : the run's gyro
        low-pass (a firmware structure's own parameter takes precedence, as in the kernel)
    which : "both" (a tuple), "inner" or "outer" (one `Margins`)

    Examples
    --------
    Kruk's roll loops (angle P 5, rate PID 4 / 2 / 0.08) at 400 Hz, motor lag 0.09 s, the
    vehicle's inertia (the cascade's output is torque), no gyro filter:

    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> from rotortune.dynamics.compile import gains_vector
    >>> kruk = load_vehicle("kruk")
    >>> g = gains_vector(kruk.spec.controller)
    >>> i_xx = float(kruk.inertia[0, 0])
    >>> inner, outer = loop_margins(i_xx, g, "roll", dt=1 / 400, lag_s=0.09)
    >>> {k: round(v, 2) for k, v in inner.to_dict().items() if isinstance(v, float)}
    {'gain_margin_db': 47.27, 'phase_margin_deg': 56.04, 'delay_margin_s': 0.1,
     'crossover_hz': 1.57, 'delay_margin_required_s': 0.0}
    >>> round(outer.gain_margin_db, 2), round(outer.phase_margin_deg, 2), inner.ok, outer.ok
    (8.17, 55.22, True, True)

    Twenty times the rate P: a faster loop, too little phase margin.

    >>> fast = g.copy()
    >>> fast[G_P] *= 20
    >>> m = loop_margins(i_xx, fast, "roll", dt=1 / 400, lag_s=0.09, which="inner")
    >>> round(m.phase_margin_deg, 2), round(m.crossover_hz, 2), m.ok
    (11.53, 8.51, False)
    """
    sign = -1.0 if (loop == "vertical" and gains[F0 + F_STRUCTURE] == STRUCTURE_ARDUPILOT) \
        else 1.0  # ArduPilot's vertical output is throttle up; the others push down (NED)
    plant = LoopPlant(sign / scale, dt, substeps, lag_s, _gyro_hz(gains, gyro_cutoff_hz),
                      compute_delay)
    return plant_margins(gains, loop, plant, which, delay_required_s=delay_required_s)


def plant_margins(gains: np.ndarray, loop: str, plant: LoopPlant, which: str = "both", *,
                  delay_required_s: float = 0.0):
    """(inner, outer) margins of one loop of a gains vector on a `LoopPlant` (a corner's,
    `corner_plant`, or any plant a caller builds: a Monte Carlo sample's); `which` as
    `loop_margins`."""
    parts = ("inner", "outer") if which == "both" else (which,)
    out = []
    for part in parts:
        m = _margins(loop_model(gains, loop, plant, part))
        out.append(Margins(m.gain_margin_db, m.phase_margin_deg, m.delay_margin_s,
                           m.crossover_hz, delay_required_s=delay_required_s))
    return tuple(out) if which == "both" else out[0]


def gyro_cutoff_hz(gains: np.ndarray, options_gyro_hz: float | None) -> float:
    """The gyro cutoff the kernel runs: a firmware structure's own parameter, else the run's
    option (the vehicle file's ``sensors.gyro_cutoff_hz``)."""
    return _gyro_hz(gains, options_gyro_hz)


# --------------------------------------------------------------- over the plant corners
def equivalent_lag(rise_s: float, fall_s: float) -> float:
    """The time constant of the symmetric first-order lag that acts on an oscillation as the
    kernel's motors do (rising at `rise_s`, falling at `fall_s`): their describing function.

    A small sinusoid through the asymmetric lag comes out with the same gain and phase as
    through a symmetric one of this time constant, to within 1 % from 0.3 to 30 Hz (the
    output's mean shifts, which the loop's integrators take up); it lies near the mean of the
    two, between their geometric and arithmetic means. In the high-frequency limit used here:
    the offset `s` balancing rise and fall, then the fundamental of the output's rate.

    >>> round(equivalent_lag(0.06, 0.09), 4), equivalent_lag(0.05, 0.05)
    (0.0744, 0.05)
    """
    if rise_s == fall_s:
        return float(rise_s)

    def balance(s):  # the mean rate is zero: rising parts over rise_s, falling over fall_s
        phi = np.arcsin(s)
        up = 2 * np.cos(phi) - s * (np.pi - 2 * phi)
        return up / rise_s + (-2 * np.pi * s - up) / fall_s

    s = brentq(balance, -1.0 + 1e-12, 1.0 - 1e-12)
    phi = np.arcsin(s)
    up = (np.pi - 2 * phi) / 2 + np.sin(2 * phi) / 2 - 2 * s * np.cos(phi)
    return float(np.pi / (up / rise_s + (np.pi - up) / fall_s))


def delay_required(dt: float, rise_s: float | None, *, periods: float = DELAY_PERIODS,
                   lag_factor: float = DELAY_LAG_FACTOR) -> float:
    """The delay margin a loop must have: `periods` control periods plus `lag_factor` times
    the motors' rise time.

    >>> round(delay_required(1 / 400, 0.06), 4)
    0.065
    """
    return periods * dt + lag_factor * (rise_s or 0.0)


@dataclass(frozen=True)
class _Run:
    """What the margins take of the way the kernel runs (from `SimOptions`)."""

    dt: float
    substeps: int
    lag: tuple[float, float] | None
    gyro_hz: float | None
    compute_delay: bool
    rotor: bool = False  # the rotors' momentum runs (the vehicle gives it, the run keeps it)


def _run_of(vehicle: Vehicle, options: SimOptions) -> _Run:
    cv = compiled(vehicle)
    lag = options.motor_lag_s if options.motor_lag_s is not None else cv.motor_lag_s
    gyro = (options.gyro_cutoff_hz if options.gyro_cutoff_hz is not None
            else vehicle.spec.sensors.gyro_cutoff_hz)
    return _Run(1.0 / vehicle.spec.loop_rate_hz, int(options.substeps),
                tuple(lag) if options.motor_lag and lag is not None else None, gyro,
                bool(options.compute_delay),
                bool(options.rotor_inertia and np.any(cv.rotor_inertia > 0)))


def corner_plant(vehicle: Vehicle, gains: np.ndarray, loop: str, corner: Corner,
                 options: SimOptions = SimOptions(), *, motor_lag: str = "equivalent"
                 ) -> LoopPlant:
    """The `LoopPlant` of one loop at one corner: the output path's gain at hover at the
    corner's battery over its true inertia (or mass), the motors' lag scaled by its lag
    factor (``motor_lag``: "equivalent", `equivalent_lag` of rise and fall, what an
    oscillation sees; "slower", the slower of the two), the run's sub-steps, gyro filter and
    delay."""
    cv = compiled(vehicle)
    run = _run_of(vehicle, options)
    hp = hover_point(cv, gains, corner.voltage_v(cv), corner.mass_scale)
    k = LOOPS.index(loop)
    scale = (cv.mass_kg * corner.mass_scale if loop == "vertical"
             else cv.inertia[k, k] * corner.inertia_scale)
    lag = None
    if run.lag is not None:
        lag = corner.lag_scale * (max(run.lag) if motor_lag == "slower"
                                  else equivalent_lag(*run.lag))
    return plant_at_hover(hp, gains, loop, scale, dt=run.dt, substeps=run.substeps,
                          lag_s=lag, gyro_hz=_gyro_hz(gains, run.gyro_hz),
                          compute_delay=run.compute_delay or corner.compute_delay,
                          rotor=run.rotor, rotor_scale=corner.rotor_scale)


def plant_at_hover(hp: HoverPoint, gains: np.ndarray, loop: str, scale: float, *, dt: float,
                   substeps: int, lag_s: float | None, gyro_hz: float, compute_delay: bool,
                   rotor: bool, rotor_scale: float = 1.0) -> LoopPlant:
    """The `LoopPlant` of one loop from a hover point of its plant (`hover_point`): the
    output path's gain there over `scale` (the true inertia about the loop's axis, or the
    mass), the rotors' reaction where `rotor` (their momentum times `rotor_scale`), and what
    the gains' filters need of the hover
    (ArduPilot's throttle for its harmonic notch, every rotor's frequency for PX4's ESC-RPM
    notches). `corner_plant` and a Monte Carlo sample's margins both build theirs here."""
    k = LOOPS.index(loop)
    row = 3 if loop == "vertical" else k
    structure = gains[F0 + F_STRUCTURE]
    # the rotors' reaction (-dh/dt) about the loop's axis, where the run has them
    momentum = (0.0 if loop == "vertical" or not rotor
                else -float(rotor_scale * hp.momentum[k, k] / scale))
    return LoopPlant(float(hp.jacobian[row, row] / scale), dt, substeps, lag_s, gyro_hz,
                     compute_delay, delayed_gain=float(hp.delayed[row, row] / scale),
                     batt_feedback=hp.feedback, momentum_gain=momentum,
                     throttle=hp.collective if structure == STRUCTURE_ARDUPILOT else 0.0,
                     rotor_hz=tuple(float(f) for f in hp.rotor_hz)
                     if structure == STRUCTURE_PX4 and gains[F0 + F_DNF] > 0 else ())


def _worst(per_corner: list[tuple[str, Margins]], required: float) -> Margins:
    def pick(key):  # ties (unstable corners: no phase margin) go to the lowest gain margin
        return min(per_corner, key=lambda cm: (key(cm[1]), cm[1].gain_margin_db))

    gm_name, gm = pick(lambda m: m.gain_margin_db)
    pm_name, pm = pick(lambda m: m.phase_margin_deg)
    dm_name, dm = pick(lambda m: m.delay_margin_s)
    decisive = min(per_corner, key=lambda cm: (_slack(cm[1], required),
                                               cm[1].gain_margin_db))[0]
    return Margins(gm.gain_margin_db, pm.phase_margin_deg, dm.delay_margin_s, pm.crossover_hz,
                   decisive, required, gm_name, pm_name, dm_name)


def _slack(m: Margins, required: float) -> float:
    """The smallest of the margins' ratios to their requirements, less one (negative: one
    is missed)."""
    if not np.isfinite(m.gain_margin_db) and m.gain_margin_db < 0:
        return -np.inf
    gm = m.gain_margin_db / REQUIRED_GM_DB - 1.0
    pm = m.phase_margin_deg / REQUIRED_PM_DEG - 1.0
    dm = m.delay_margin_s / required - 1.0 if required > 0 else np.inf
    return min(gm, pm, dm)


def vehicle_margins(vehicle: Vehicle, gains: np.ndarray, loops: Sequence[str] = LOOPS, *,
                    options: SimOptions = SimOptions(),
                    robust: str | Sequence[Perturbation] = "cautious",
                    which: str = "both", delay_periods: float = DELAY_PERIODS,
                    delay_lag_factor: float = DELAY_LAG_FACTOR,
                    motor_lag: str = "equivalent") -> dict:
    """Margins of every loop of `loops` that has gains, each the worst over the plant
    corners (`corners` of the robust set `robust`: a kind or the perturbations), for a run
    as `options` say (motor lag, sub-steps, gyro filter, compute delay).

    Returns loop -> (inner, outer) `Margins` (``which="both"``) or one `Margins`; the delay
    margin required is `delay_required` with `delay_periods` and `delay_lag_factor`.
    """
    run = _run_of(vehicle, options)
    perts = vehicle_robust_set(vehicle, robust) if isinstance(robust, str) else list(robust)
    cs = corners(perts)
    required = delay_required(run.dt, None if run.lag is None else run.lag[0],
                              periods=delay_periods, lag_factor=delay_lag_factor)
    parts = ("inner", "outer") if which == "both" else (which,)
    out = {}
    for loop in loops:
        if gains[LOOPS.index(loop) * N_GAIN + G_P] <= 0:
            continue
        # one batch per run kind: a corner with the compute delay has a state more
        groups: dict[bool, list[tuple[int, LoopPlant]]] = {}
        for i, corner in enumerate(cs):
            plant = corner_plant(vehicle, gains, loop, corner, options, motor_lag=motor_lag)
            groups.setdefault(plant.compute_delay, []).append((i, plant))
        res = []
        for part in parts:
            found: list = [None] * len(cs)
            for items in groups.values():
                plants = _Plants.of([p for _, p in items])
                a, b, c, _, _ = _models(gains, loop, plants, part, True)
                for (i, _), m in zip(items, _margins_of(a, b, c, plants.dt)):
                    found[i] = m
            res.append(_worst([(corner.name, m) for corner, m in zip(cs, found)], required))
        out[loop] = tuple(res) if which == "both" else res[0]
    return out


__all__ = ["BATTERY_LEVELS", "Corner", "DELAY_LAG_FACTOR", "DELAY_PERIODS", "HoverPoint",
           "LoopModel", "LoopPlant", "Margins", "REQUIRED_GM_DB", "REQUIRED_PM_DEG",
           "corner_plant", "corners", "delay_required", "equivalent_lag", "gyro_cutoff_hz",
           "hover_point", "loop_margins", "plant_margins",
           "loop_model", "outer_gain", "vehicle_margins"]
