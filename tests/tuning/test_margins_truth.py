"""The predicted gain margins against the kernel: every structure, both reference vehicles,
every loop (inner and outer of roll, pitch, yaw, vertical); and Kruk's roll and yaw loops
with the gyro filters `rotortune filters` proposes for PX4 and ArduPilot.

Each loop's gain is scaled in the kernel (inner: P, I and D together; outer: its P) to 0.8x
and 1.25x its predicted gain margin (`vehicle_margins`: the worst corner over the robust set
and the battery), at the corner that gives it, with no noise and a small doublet so that the
loop stays linear: at 0.8x it settles, at 1.25x it does not. Where the margin is beyond 40 dB
(or infinite) only 0.8x of 40 dB is run, and the 1.25x side is skipped with the reason in its id.

The runs are the tuner's: the kernel (`dynamics.kernel.run_batch`, all the scaled candidates
of one plant and corner in one compiled call) on the corner's options vector as
`tuning.robust.perturb` makes it (mass, inertia, battery, motor lag), with rise and fall
times as the vehicle file has them. The one-axis plants hold a firmware's collective at its
nominal hover parameter, which carries the weight only at the battery it was derived for;
the attitude loops' runs set it to the corner's hover (`hover_point`), where the margins are
taken, so the kernel runs the operating point they describe (the cascade's one-axis runs
hold the corner's weight, the rotors' speeds and so their momentum following it).

The judge is an envelope test of the loop's fast signal (its rate, or climb rate) less the
same run without the doublet (the trim's own settling). A mode that grows or decays by e²
within 20 ms (faster than 100/s: the cascade yaw's Nyquist mode, some 250/s at 1.25x) is
judged there, from the doublet's first edge over 2/sigma (sigma its rate): later a growing
one meets the mixer's limits, whose clipping (yaw given up first) may bring it back to rest,
a nonlinear outcome the linear margin does not speak of. Slower modes are judged over the
whole run: the envelope
demodulated at the frequency of the mode the gain margin is about (the linear model's
closed-loop pole that leaves the unit circle); `sim.verdict` is not used because its floors
are absolute (0.05 rad/s): a slowly growing 0.2 Hz yaw oscillation from a linear-sized doublet
stays below them for a minute, and a lightly damped loop at 0.8x (a phase margin of a few
degrees) decays over tens of seconds, which its window calls sustained. "Settles": the run
finished and the oscillation's envelope at the end is below half its level after the doublet;
runs last long enough for the linear model's decay (or growth) to reach a factor four.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import pytest

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.control.layout import (
    F0,
    F_HOVER,
    F_STRUCTURE,
    G_D,
    G_I,
    G_OUTER,
    G_P,
    LOOPS,
    N_GAIN,
    STRUCTURE_CASCADE,
)
from rotortune.dynamics.compile import SimOptions, gains_vector, options_vector
from rotortune.dynamics.kernel import N_CHANNELS, N_NOISE, run_batch
from rotortune.dynamics.layout import O_V0
from rotortune.sim.run import compiled, hover_state, plant_arrays
from rotortune.tuning.margins import (
    corner_plant,
    corners,
    equivalent_lag,
    hover_point,
    loop_model,
    vehicle_margins,
)
from rotortune.tuning.robust import perturb, vehicle_robust_set

VEHICLES = ("kruk", "falcon-v5")
STRUCTURES = ("cascade", "px4", "ardupilot")
PARTS = ("inner", "outer")
SETTLES, GROWS = 0.8, 1.25
CAP_DB = 40.0          # beyond this a gain margin is no longer a number to check
DECAY = 4.0            # the factor the linear model's envelope reaches by the end of a run
SETTLED = 0.5          # "settles": the envelope at the end below this share of its start
DOUBLET_S = (0.2, 0.5, 0.8)  # on, reversed, off
MAX_S = 120.0
#: a mode faster than this (1/s: e² within 20 ms, some ten periods at 400 Hz) is judged in
#: its first few periods after the doublet's first edge, while still small
FAST_MODE = 100.0


@cache
def _vehicle(name):
    return load_vehicle(name)


#: the firmwares with the gyro filters `rotortune filters` proposes (notches and low-pass,
#: ArduPilot's harmonic notch in throttle mode), on Kruk's attitude loops
FILTERED = ("px4+filters", "ardupilot+filters")
FILTERED_LOOPS = ("roll", "yaw")


@cache
def _gains(vehicle: str, structure: str) -> np.ndarray:
    from rotortune.tuning.filters import propose_filters

    v = _vehicle(vehicle)
    base, _, extra = structure.partition("+")
    params = propose_filters(v, firmware=base)["parameters"] if extra == "filters" else {}
    ctl = v.spec.controller if base == "cascade" else Controller(structure=base, params=params)
    return gains_vector(ctl, v)  # a firmware's defaults, completed for the vehicle


@cache
def _margins(vehicle: str, structure: str) -> dict:
    return vehicle_margins(_vehicle(vehicle), _gains(vehicle, structure))


@dataclass(frozen=True)
class Case:
    vehicle: str
    structure: str
    loop: str
    part: str
    factor: float       # the multiple of the predicted gain margin run
    gm_db: float
    corner: str

    @property
    def id(self) -> str:
        return f"{self.vehicle}-{self.structure}-{self.loop}-{self.part}-{self.factor:g}x"


def _cases() -> list:
    out = []
    runs = [(v, s, LOOPS) for v in VEHICLES for s in STRUCTURES]
    runs += [("kruk", s, FILTERED_LOOPS) for s in FILTERED]
    for vehicle, structure, loops in runs:
        margins = _margins(vehicle, structure)
        for loop in loops:
            for k, part in enumerate(PARTS):
                m = margins[loop][k]
                gm = m.gain_margin_db
                c = Case(vehicle, structure, loop, part, SETTLES, gm, m.gain_margin_corner)
                out.append(pytest.param(c, id=c.id))
                c = Case(vehicle, structure, loop, part, GROWS, gm, m.gain_margin_corner)
                if gm > CAP_DB:
                    reason = (f"GM {gm:.1f} dB beyond {CAP_DB:g} dB: 1.25x not checked"
                              if np.isfinite(gm) else "GM infinite: 1.25x not checked")
                    out.append(pytest.param(c, id=f"{c.id}-skipped-{reason.split(':')[0]}"
                                            .replace(" ", "_"),
                                            marks=pytest.mark.skip(reason=reason)))
                else:
                    out.append(pytest.param(c, id=c.id))
    return out


def _scaled(case: Case) -> np.ndarray:
    """The case's gains: the loop scaled to `factor` x its gain margin (0.8x 40 dB beyond
    the cap); a firmware's attitude runs at the corner's hover collective."""
    g = _gains(case.vehicle, case.structure).copy()
    scale = case.factor * 10 ** (min(case.gm_db, CAP_DB) / 20)
    b = LOOPS.index(case.loop) * N_GAIN
    for gi in ((G_P, G_I, G_D) if case.part == "inner" else (G_OUTER,)):
        g[b + gi] *= scale
    return _at_hover(case.vehicle, case.structure, case.loop, case.corner, g)


def _at_hover(vehicle: str, structure: str, loop: str, corner_name: str, g: np.ndarray):
    """`g` with a firmware's hover collective at the corner's hover for an attitude loop's
    one-axis run (the plant holds the collective at that parameter)."""
    if loop != "vertical" and structure != "cascade":
        corner = _corner(vehicle, corner_name)
        cv = compiled(_vehicle(vehicle))
        g = g.copy()
        g[F0 + F_HOVER] = hover_point(cv, _gains(vehicle, structure), corner.voltage_v(cv),
                                      corner.mass_scale).collective
    return g


def _corner(vehicle: str, name: str):
    return next(c for c in corners(vehicle_robust_set(_vehicle(vehicle))) if c.name == name)


def _mode(case: Case, g: np.ndarray) -> tuple[float, float]:
    """(frequency [Hz], growth rate [1/s]) of the least damped oscillatory closed-loop mode
    of the scaled loop's linear model."""
    v = _vehicle(case.vehicle)
    plant = corner_plant(v, g, case.loop, _corner(case.vehicle, case.corner),
                         SimOptions(inner_only=case.part == "inner"))
    model = loop_model(g, case.loop, plant, case.part)
    poles = model.poles[1]
    osc = poles[np.abs(np.angle(poles)) > 2 * np.pi * 0.01 * model.dt]  # above 0.01 Hz
    p = osc[np.argmax(np.abs(osc))]
    return abs(np.angle(p)) / model.dt / (2 * np.pi), np.log(abs(p)) / model.dt


def _envelope(y: np.ndarray, dt: float, hz: float) -> np.ndarray:
    """The amplitude of `y` at `hz`: its phasor there, averaged over one period at a time
    (what lies at DC or twice the frequency averages out)."""
    n = max(int(round(1.0 / (hz * dt))), 2)
    t = np.arange(len(y)) * dt
    phasor = np.convolve(y * np.exp(-2j * np.pi * hz * t), np.ones(n) / n, mode="valid")
    return 2.0 * np.abs(phasor)


def _kernel(vehicle: str, plant: str, corner_name: str, gains: np.ndarray, ref: np.ndarray,
            opts: SimOptions):
    """The kernel on one plant at one corner, every row of `gains` in one compiled call, as
    the tuner runs its robust set: (true outputs (c, n, 8), steps, stable)."""
    v = _vehicle(vehicle)
    cv = compiled(v)
    n, c = len(ref), len(gains)
    corner = _corner(vehicle, corner_name)
    o = options_vector(cv, plant, v.spec.loop_rate_hz, n / v.spec.loop_rate_hz, opts,
                       v.spec.sensors.gyro_cutoff_hz)
    o = perturb(cv, o, corner.perturbation())
    o[O_V0] = corner.voltage_v(cv)
    true = np.zeros((c, n, N_CHANNELS))
    steps, stable = np.zeros(c, dtype=np.int64), np.zeros(c, dtype=np.int64)
    arrays = plant_arrays(cv)
    if plant != "vertical" and gains[0, F0 + F_STRUCTURE] == STRUCTURE_CASCADE:
        # the cascade's one-axis plant holds the nominal weight's collective: hold the
        # corner's, where the margins are (the rotors' speed, and so their momentum, follow)
        arrays = arrays._replace(hover_thrust_n=cv.hover_thrust_n * corner.mass_scale)
    run_batch(arrays, np.ascontiguousarray(gains), o, ref, np.zeros((n, N_NOISE)),
              np.zeros(N_NOISE), hover_state(ref, opts.inner_only), true, steps, stable,
              np.zeros(c), np.zeros(c), np.zeros(c, dtype=np.int64))
    return true, steps, stable


@cache
def _runs() -> dict:
    """Every case run in the kernel, grouped by plant and corner (one compiled call each):
    case id -> (finished, envelope after the doublet, at the end, Hz, model's rate)."""
    groups: dict = {}
    for p in _cases():
        case = p.values[0]
        if case.factor == GROWS and case.gm_db > CAP_DB:
            continue
        groups.setdefault((case.vehicle, case.loop, case.part, case.corner), []).append(case)
    out = {}
    for (vehicle, loop, part, corner_name), cases in groups.items():
        rate = _vehicle(vehicle).spec.loop_rate_hz
        gains = np.array([_scaled(c) for c in cases])
        modes = [_mode(c, g) for c, g in zip(cases, gains)]
        longest = max(np.log(DECAY) / max(abs(s), 1e-3) + 4.0 / hz for hz, s in modes)
        duration = min(DOUBLET_S[2] + 1.0 + longest, MAX_S)
        n = int(duration * rate)
        t = np.arange(n) / rate
        inner = part == "inner"
        col = 3 if loop == "vertical" else LOOPS.index(loop)
        # a doublet of the rate (climb rate), or of the angle (altitude), that kicks the
        # loop's output no harder than the nominal gains' would: linear
        amp = 0.05 if inner or loop == "vertical" else np.deg2rad(0.3)
        amp /= max(1.0, max(c.factor * 10 ** (min(c.gm_db, CAP_DB) / 20) for c in cases))
        ref = np.zeros((n, 4))
        ref[(t >= DOUBLET_S[0]) & (t < DOUBLET_S[1]), col] = amp
        ref[(t >= DOUBLET_S[1]) & (t < DOUBLET_S[2]), col] = -amp
        opts = SimOptions(noise=False, inner_only=inner)
        true, steps, stable = _kernel(vehicle, loop, corner_name, gains, ref, opts)
        # less the run without the doublet: the trim's own slow settling (an asymmetric
        # vehicle's residual torque at a corner's hover, 5e-5 rad/s) is not the loop's mode
        trim, _, _ = _kernel(vehicle, loop, corner_name, gains, np.zeros((n, 4)), opts)
        true = true - trim
        fast = -true[:, :, 7] if loop == "vertical" else true[:, :, 3 + col]
        for i, case in enumerate(cases):
            hz, sigma = modes[i]
            finished = bool(stable[i]) and steps[i] == n
            if not finished:
                out[case.id] = (False, np.nan, np.nan, hz, sigma)
                continue
            env = _envelope(fast[i], 1.0 / rate, hz)
            period = int(rate / hz)
            if abs(sigma) > FAST_MODE:
                # a mode that grows or decays by e² within 20 ms: judged there, while it is
                # small (linear), from the first edge on; a growing one later meets the
                # mixer's limits, whose clipping may bring it to rest
                start = int(DOUBLET_S[0] * rate) + 2 * period
                end = start + max(int(2.0 / abs(sigma) * rate), 2 * period)
                early = env[start:start + period].mean()
                late = env[end:end + period].mean()
            else:
                start = int((DOUBLET_S[2] + 0.2) * rate)
                early = env[start:start + 2 * period].max()
                late = env[-2 * period:].mean()
            out[case.id] = (True, float(early), float(late), hz, sigma)
    return out


@pytest.mark.parametrize("case", _cases())
def test_gain_margin_is_where_the_kernel_stops_settling(case):
    finished, early, late, hz, sigma = _runs()[case.id]
    settled = finished and late < SETTLED * early
    what = (f"{case.id}: GM {case.gm_db:.2f} dB at '{case.corner}', mode {hz:.2f} Hz "
            f"(model: {sigma:+.3f}/s), envelope {early:.3g} -> {late:.3g}"
            + ("" if finished else ", diverged"))
    if case.factor == SETTLES:
        assert settled, what
    else:
        assert not settled, what


@pytest.mark.parametrize("structure", STRUCTURES)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_linear_model_is_the_kernel_to_first_order(vehicle, structure):
    """Every loop's linear model (`loop_model`, closed) against the kernel's response to a
    small step of its reference, less the kernel's run without one (the trim transient): at
    the heaviest corner, with the compute delay on and the motors' rise and fall both at
    their `equivalent_lag` (the model's one approximation is that time constant for an
    asymmetric lag), they agree to 1 % of the response."""
    v = _vehicle(vehicle)
    tau = equivalent_lag(*compiled(v).motor_lag_s)
    corner = "heavy, sluggish, empty"
    g = _gains(vehicle, structure)
    n = 1200
    for loop in LOOPS:
        k = LOOPS.index(loop)
        for part in PARTS:
            opts = SimOptions(noise=False, inner_only=part == "inner", motor_lag_s=(tau, tau),
                              compute_delay=True)
            plant = corner_plant(v, g, loop, _corner(vehicle, corner), opts)
            model = loop_model(g, loop, plant, part, reduce=False).closed()
            col = 3 if loop == "vertical" else k
            amp = 0.05 if part == "inner" or loop == "vertical" else np.deg2rad(0.5)
            ref = np.zeros((n, 4))
            ref[n // 10:, col] = amp
            run = _at_hover(vehicle, structure, loop, corner, g)[None]
            on, _, _ = _kernel(vehicle, loop, corner, run, ref, opts)
            off, _, _ = _kernel(vehicle, loop, corner, run, np.zeros((n, 4)), opts)
            x = np.zeros(model.a.shape[0])
            lin = np.zeros(n)
            for i in range(n):  # the model's rate (climb rate) output
                lin[i] = model.c[2] @ x + model.d[2, 0] * ref[i, col]
                x = model.a @ x + model.b[:, 0] * ref[i, col]
            if loop == "vertical":
                kern, lin = -(on[0, :, 7] - off[0, :, 7]), -lin
            else:
                kern = on[0, :, 3 + k] - off[0, :, 3 + k]
            err = np.abs(kern - lin).max() / np.abs(kern).max()
            assert err < 0.01, f"{vehicle} {structure} {loop} {part}: {err:.2%} off the kernel"
