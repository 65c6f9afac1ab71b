"""Reference signals: preset signal shapes and the scenarios that put them on channels.

The signal functions are pure and vectorised (time in s in, SI values out). A `Scenario`
(from a YAML file or a builtin by name) puts one signal on each reference channel and
turns it into the SI reference arrays a simulation follows.

Examples
--------
>>> import numpy as np
>>> from rotortune.sim.signals import doublet, load_scenario
>>> doublet(np.array([0.4, 0.5, 1.4, 1.5, 2.5]), t0_s=0.5, amplitude=2.0, width_s=1.0)
array([ 0.,  2.,  2., -2.,  0.])
>>> s = load_scenario("roll-step")
>>> t = s.time(400)
>>> len(t), float(t[1])
(1600, 0.0025)
>>> round(float(np.rad2deg(s.reference(t)["roll_rad"][-1])), 6)
10.0
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal, Union, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from rotortune.core.errors import InputError
from rotortune.core.yamlfile import error_message, field_path, line_of, read_yaml, validate

CHANNELS = ("roll", "pitch", "yaw", "altitude")
"""Reference channels: three angles (rad inside, degrees in files) and altitude (m, up)."""

_REFERENCE_KEYS = {"roll": "roll_rad", "pitch": "pitch_rad", "yaw": "yaw_rad",
                   "altitude": "altitude_m"}
_AXIS_CHANNEL = {"roll": "roll", "pitch": "pitch", "yaw": "yaw", "vertical": "altitude"}
_PRBS_ORDERS = (2, 20)


# --- preset signal functions ---------------------------------------------------------------

def _positive(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"must be positive (got {value!r})", field=name)


def _later(name: str, value: float, earlier_name: str, earlier: float) -> None:
    if not value > earlier:
        raise InputError(f"must be later than {earlier_name} ({value!r} s <= {earlier!r} s)",
                         field=name)


def _interval(t: np.ndarray, t0: float, width: float) -> np.ndarray:
    """Index k of the interval [t0 + k w, t0 + (k+1) w) holding each t, as float.

    The edges are the floating-point values ``t0 + k * w``; a plain ``floor((t - t0) / w)``
    can land one interval early exactly on an edge (0.3 / 0.1 = 2.999...), so the estimate is
    corrected against the edges themselves. Switching is then ``t >= edge``, as in `step`.
    """
    k = np.floor((t - t0) / width)
    k += t0 + (k + 1) * width <= t
    k -= t0 + k * width > t
    return k


def _time(t) -> np.ndarray:
    return np.asarray(t, dtype=float)


def step(t, *, t0_s: float = 0.0, amplitude: float = 1.0, initial: float = 0.0) -> np.ndarray:
    """Step of size `amplitude` from `initial` at `t0_s`.

    Parameters
    ----------
    t : array_like
        Time, s.
    t0_s : float
        Instant of the step, s; the value at ``t == t0_s`` is already the new one.
    amplitude : float
        Size of the step: the value is ``initial + amplitude`` from `t0_s` on.
    initial : float
        Value before `t0_s`.

    Returns
    -------
    ndarray
        The signal, shaped like `t`.
    """
    t = _time(t)
    return np.where(t >= t0_s, initial + amplitude, initial)


def staircase(t, *, levels, step_s: float, t0_s: float = 0.0) -> np.ndarray:
    """Levels held `step_s` each, from `t0_s`; zero before, the last level held after.

    Parameters
    ----------
    t : array_like
        Time, s.
    levels : sequence of float
        Level k holds on ``[t0_s + k step_s, t0_s + (k+1) step_s)``.
    step_s : float
        Duration of each level, s (> 0).
    t0_s : float
        Start of the first level, s.
    """
    t = _time(t)
    levels = np.asarray(levels, dtype=float)
    if levels.ndim != 1 or levels.size == 0:
        raise InputError("needs at least one level (a list of numbers)", field="levels")
    _positive("step_s", step_s)
    k = _interval(t, t0_s, step_s)
    idx = np.clip(np.where(k >= 0, k, 0), 0, levels.size - 1).astype(int)
    return np.where(k >= 0, levels[idx], 0.0)


def doublet(t, *, t0_s: float, amplitude: float, width_s: float) -> np.ndarray:
    """Doublet: ``+amplitude`` for `width_s` from `t0_s`, then ``-amplitude`` for `width_s`.

    Zero before `t0_s` and from ``t0_s + 2 width_s`` on. The value at each switching instant
    is the one after it.

    Parameters
    ----------
    t : array_like
        Time, s.
    t0_s : float
        Start of the first pulse, s.
    amplitude : float
        Height of the pulses.
    width_s : float
        Width of each pulse, s (> 0).
    """
    t = _time(t)
    _positive("width_s", width_s)
    k = _interval(t, t0_s, width_s)
    return np.select([k == 0, k == 1], [amplitude, -amplitude], 0.0)


def square(t, *, amplitude: float, period_s: float, t0_s: float = 0.0,
           offset: float = 0.0) -> np.ndarray:
    """Square wave ``offset ± amplitude`` from `t0_s`, the first half period high; zero before.

    Parameters
    ----------
    t : array_like
        Time, s.
    amplitude : float
        Half the peak-to-peak swing.
    period_s : float
        Period, s (> 0).
    t0_s : float
        Start, s.
    offset : float
        Mean value once started.
    """
    t = _time(t)
    _positive("period_s", period_s)
    k = _interval(t, t0_s, period_s / 2)
    wave = offset + amplitude * (1.0 - 2.0 * np.mod(k, 2))
    return np.where(k >= 0, wave, 0.0)


def ramp(t, *, t0_s: float, t1_s: float, amplitude: float) -> np.ndarray:
    """Zero before `t0_s`, linear to `amplitude` at `t1_s`, held after.

    Parameters
    ----------
    t : array_like
        Time, s.
    t0_s, t1_s : float
        Start and end of the ramp, s (``t1_s > t0_s``).
    amplitude : float
        Value reached at `t1_s`.
    """
    t = _time(t)
    _later("t1_s", t1_s, "t0_s", t0_s)
    return np.interp(t, [t0_s, t1_s], [0.0, amplitude])


def sine(t, *, amplitude: float, frequency_hz: float, t0_s: float = 0.0,
         phase_rad: float = 0.0) -> np.ndarray:
    """``amplitude sin(2 pi f (t - t0) + phase)`` from `t0_s`; zero before.

    Parameters
    ----------
    t : array_like
        Time, s.
    amplitude : float
    frequency_hz : float
        Frequency, Hz (> 0).
    t0_s : float
        Start, s.
    phase_rad : float
        Phase at `t0_s`, rad (a non-zero phase starts with a jump).
    """
    t = _time(t)
    _positive("frequency_hz", frequency_hz)
    wave = amplitude * np.sin(2 * np.pi * frequency_hz * (t - t0_s) + phase_rad)
    return np.where(t >= t0_s, wave, 0.0)


def chirp(t, *, amplitude: float, f0_hz: float, f1_hz: float, t0_s: float, t1_s: float,
          method: Literal["linear", "logarithmic"] = "linear") -> np.ndarray:
    """Frequency sweep ``amplitude sin(phase)`` from `f0_hz` at `t0_s` to `f1_hz` at `t1_s`.

    The phase is zero at `t0_s` (the sweep starts without a jump); the instantaneous
    frequency ``f(tau)``, ``tau = t - t0_s``, ``T = t1_s - t0_s``, is
    ``f0 + (f1 - f0) tau / T`` (linear) or ``f0 (f1 / f0) ** (tau / T)`` (logarithmic), as
    `scipy.signal.chirp` computes it. Zero outside ``[t0_s, t1_s]``.

    Parameters
    ----------
    t : array_like
        Time, s.
    amplitude : float
    f0_hz, f1_hz : float
        Start and end frequencies, Hz (>= 0 for linear, > 0 for logarithmic).
    t0_s, t1_s : float
        Start and end of the sweep, s (``t1_s > t0_s``).
    method : {"linear", "logarithmic"}
    """
    t = _time(t)
    if method not in ("linear", "logarithmic"):
        raise InputError(f"must be 'linear' or 'logarithmic' (got {method!r})", field="method")
    _later("t1_s", t1_s, "t0_s", t0_s)
    for name, f in (("f0_hz", f0_hz), ("f1_hz", f1_hz)):
        if method == "logarithmic":
            _positive(name, f)
        elif not (np.isfinite(f) and f >= 0):
            raise InputError(f"must be a frequency >= 0 Hz (got {f!r})", field=name)
    tau = t - t0_s
    # phi = -90 degrees turns scipy's cosine into a sine that starts at zero.
    import scipy.signal  # on use: it takes seconds to import

    wave = amplitude * scipy.signal.chirp(tau, f0_hz, t1_s - t0_s, f1_hz, method=method,
                                          phi=-90.0)
    return np.where((t >= t0_s) & (t <= t1_s), wave, 0.0)


def prbs(t, *, amplitude: float, bit_s: float, t0_s: float = 0.0, seed: int = 0,
         order: int = 7) -> np.ndarray:
    """Pseudo-random binary sequence of ``±amplitude``, each bit held `bit_s`, from `t0_s`.

    A maximum-length LFSR sequence (`scipy.signal.max_len_seq`): it repeats every
    ``2**order - 1`` bits and has one more ``+amplitude`` bit than ``-amplitude`` bits per
    period. Zero before `t0_s`.

    Parameters
    ----------
    t : array_like
        Time, s.
    amplitude : float
    bit_s : float
        Duration of one bit, s (> 0).
    t0_s : float
        Start, s.
    seed : int
        Selects the register's initial state, ``seed mod (2**order - 1) + 1`` in binary;
        every seed gives the same sequence shifted in time.
    order : int
        Register length, 2 to 20.
    """
    t = _time(t)
    _positive("bit_s", bit_s)
    lo, hi = _PRBS_ORDERS
    if isinstance(order, bool) or int(order) != order or not lo <= order <= hi:
        raise InputError(f"must be an integer from {lo} to {hi} (got {order!r})", field="order")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise InputError(f"must be an integer >= 0 (got {seed!r})", field="seed")
    order, n = int(order), 2 ** int(order) - 1
    state = (int(seed) % n) + 1
    import scipy.signal  # on use: it takes seconds to import

    bits, _ = scipy.signal.max_len_seq(order, state=[(state >> i) & 1 for i in range(order)])
    k = _interval(t, t0_s, bit_s)
    idx = np.mod(np.where(k >= 0, k, 0), n).astype(int)
    return np.where(k >= 0, amplitude * (2.0 * bits[idx] - 1.0), 0.0)


def table(t, *, times_s, values) -> np.ndarray:
    """Piecewise-linear through (`times_s`, `values`), the end values held outside.

    Parameters
    ----------
    t : array_like
        Time, s.
    times_s : sequence of float
        Breakpoints, s, strictly increasing.
    values : sequence of float
        Value at each breakpoint.
    """
    t = _time(t)
    times = np.asarray(times_s, dtype=float)
    vals = np.asarray(values, dtype=float)
    if times.ndim != 1 or times.size == 0 or not np.all(np.isfinite(times)):
        raise InputError("needs at least one breakpoint (a list of numbers)", field="times_s")
    if vals.shape != times.shape:
        raise InputError(f"needs one value per time ({vals.size} values for {times.size} "
                         "times)", field="values")
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(f"times must be strictly increasing (times_s[{i}] = {times[i]:g} s "
                         f"follows {times[i - 1]:g} s)", field="times_s")
    return np.interp(t, times, vals)


PRESETS: Mapping[str, Callable[..., np.ndarray]] = MappingProxyType({
    f.__name__: f for f in (step, staircase, doublet, square, ramp, sine, chirp, prbs, table)})
"""The preset signal functions by their ``type:`` name in scenario files."""


# --- scenario files: validated specs ----------------------------------------------------

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


_Time = Annotated[float, Field(ge=0)]
_Duration = Annotated[float, Field(gt=0)]


class SignalSpec(_Strict):
    """One channel's signal as a scenario file gives it, validated, in the file's units.

    Fields named in `scaled` carry the channel's unit; in the file their names end in the
    channel's suffix (``amplitude_deg`` on an angle, ``amplitude_m`` on altitude).
    """

    scaled: ClassVar[tuple[str, ...]] = ()
    unit: ClassVar[str] = ""
    to_si: ClassVar[Callable[[np.ndarray], np.ndarray]] = staticmethod(np.asarray)

    @property
    def kind(self) -> str:
        """The signal type (a key of `PRESETS`)."""
        return self.type  # type: ignore[attr-defined]

    def params(self) -> dict[str, Any]:
        """Keyword arguments of the preset function, in the file's units."""
        return {k: v for k, v in self.model_dump().items() if k != "type"}

    def evaluate(self, t) -> np.ndarray:
        """The signal at times `t` (s), in SI units (rad for angles, m for altitude)."""
        # Every preset is linear in its scaled parameters, so converting the output once is
        # exact: an angle reference is np.deg2rad of the signal in degrees.
        return type(self).to_si(PRESETS[self.kind](t, **self.params()))

    def file_field(self, param: str) -> str:
        """The file's name of a preset parameter (``amplitude`` -> ``amplitude_deg``)."""
        info = type(self).model_fields.get(param)
        return param if info is None or info.alias is None else info.alias


class _Step(SignalSpec):
    type: Literal["step"]
    t0_s: _Time = 0.0
    amplitude: float
    initial: float = 0.0
    scaled: ClassVar = ("amplitude", "initial")


class _Staircase(SignalSpec):
    type: Literal["staircase"]
    levels: tuple[float, ...] = Field(min_length=1)
    step_s: _Duration
    t0_s: _Time = 0.0
    scaled: ClassVar = ("levels",)


class _Doublet(SignalSpec):
    type: Literal["doublet"]
    t0_s: _Time
    amplitude: float
    width_s: _Duration
    scaled: ClassVar = ("amplitude",)


class _Square(SignalSpec):
    type: Literal["square"]
    amplitude: float
    period_s: _Duration
    t0_s: _Time = 0.0
    offset: float = 0.0
    scaled: ClassVar = ("amplitude", "offset")


class _Ramp(SignalSpec):
    type: Literal["ramp"]
    t0_s: _Time
    t1_s: _Time
    amplitude: float
    scaled: ClassVar = ("amplitude",)


class _Sine(SignalSpec):
    type: Literal["sine"]
    amplitude: float
    frequency_hz: float = Field(gt=0)
    t0_s: _Time = 0.0
    phase_rad: float = 0.0
    scaled: ClassVar = ("amplitude",)


class _Chirp(SignalSpec):
    type: Literal["chirp"]
    amplitude: float
    f0_hz: float = Field(ge=0)
    f1_hz: float = Field(ge=0)
    t0_s: _Time
    t1_s: _Time
    method: Literal["linear", "logarithmic"] = "linear"
    scaled: ClassVar = ("amplitude",)


class _Prbs(SignalSpec):
    type: Literal["prbs"]
    amplitude: float
    bit_s: _Duration
    t0_s: _Time = 0.0
    seed: int = Field(default=0, ge=0)
    order: int = Field(default=7, ge=_PRBS_ORDERS[0], le=_PRBS_ORDERS[1])
    scaled: ClassVar = ("amplitude",)


class _Table(SignalSpec):
    type: Literal["table"]
    times_s: tuple[_Time, ...] = Field(min_length=1)
    values: tuple[float, ...] = Field(min_length=1)
    scaled: ClassVar = ("values",)


_KINDS = (_Step, _Staircase, _Doublet, _Square, _Ramp, _Sine, _Chirp, _Prbs, _Table)


def _in_unit(kind: type[SignalSpec], unit: str, to_si) -> type[SignalSpec]:
    """`kind` with its scaled fields named ``<field>_<unit>`` in files."""
    scaled = kind.scaled
    return type(f"{kind.__name__[1:]}{unit.capitalize()}", (kind,), {
        "__module__": __name__, "__doc__": f"A {kind.__name__[1:].lower()} signal in {unit}.",
        "model_config": ConfigDict(alias_generator=lambda f: f"{f}_{unit}" if f in scaled else f),
        "unit": unit, "to_si": staticmethod(to_si)})


def _by_type(kinds) -> dict[str, type[SignalSpec]]:
    return {get_args(k.model_fields["type"].annotation)[0]: k for k in kinds}


_ANGLE_KINDS = _by_type(_in_unit(k, "deg", np.deg2rad) for k in _KINDS)
_METRE_KINDS = _by_type(_in_unit(k, "m", np.asarray) for k in _KINDS)
if TYPE_CHECKING:
    # The unions are built at run time from the generated kinds; statically each is one of
    # the `SignalSpec` subclasses.
    _AngleSignal = SignalSpec
    _MetreSignal = SignalSpec
else:
    _AngleSignal = Annotated[Union[tuple(_ANGLE_KINDS.values())],  # noqa: UP007
                             Field(discriminator="type")]
    _MetreSignal = Annotated[Union[tuple(_METRE_KINDS.values())],  # noqa: UP007
                             Field(discriminator="type")]


class _Signals(_Strict):
    roll: _AngleSignal | None = None
    pitch: _AngleSignal | None = None
    yaw: _AngleSignal | None = None
    altitude: _MetreSignal | None = None


class Disturbance(_Strict):
    """A step disturbance on the vehicle from `t0_s` on (the rest of the run): body moments
    about roll, pitch, yaw (N·m, FRD: positive rolls right, pitches nose up, yaws right) and a
    force along body z (N, positive down: a downdraft, a payload picked up). The controller
    does not know it: what its integrators are for."""

    t0_s: _Time
    roll_nm: float = 0.0
    pitch_nm: float = 0.0
    yaw_nm: float = 0.0
    down_n: float = 0.0

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        """``(t0_s, roll_nm, pitch_nm, yaw_nm, down_n)``, the kernel's order."""
        return (self.t0_s, self.roll_nm, self.pitch_nm, self.yaw_nm, self.down_n)


class _ScenarioFile(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    duration_s: float = Field(gt=0, le=3600)
    plant: Literal["axis", "stand", "full"] | None = None
    axis: Literal["roll", "pitch", "yaw", "vertical"] | None = None
    signals: _Signals
    disturbance: Disturbance | None = None


# --- the scenario ------------------------------------------------------------------------

@dataclass(frozen=True)
class Scenario:
    """A reference scenario: what each channel follows, for how long, on which plant.

    Build one with `load_scenario` (a file or a builtin) or `Scenario.from_dict`.

    Attributes
    ----------
    name : str
    duration_s : float
        Length of a run, s.
    plant : {"axis", "stand", "full"} or None
        The plant the scenario is meant for (None: any).
    axis : {"roll", "pitch", "yaw", "vertical"} or None
        The axis of an axis or stand scenario.
    signals : Mapping[str, SignalSpec]
        Channel (``roll``, ``pitch``, ``yaw``, ``altitude``) -> its validated signal, in the
        file's units (degrees, metres); `reference` converts to SI.
    description : str
    disturbance : Disturbance or None
        A step disturbance the controller must reject (SI, body FRD).
    """

    name: str
    duration_s: float
    plant: str | None = None
    axis: str | None = None
    signals: Mapping[str, SignalSpec] = field(default_factory=lambda: MappingProxyType({}))
    description: str = ""
    disturbance: Disturbance | None = None

    def reference(self, t) -> dict[str, np.ndarray]:
        """The reference at times `t` (s), SI: ``roll_rad, pitch_rad, yaw_rad, altitude_m``.

        Altitude is positive up. Channels without a signal are zeros.
        """
        t = np.asarray(t, dtype=float)
        return {key: (self.signals[ch].evaluate(t) if ch in self.signals
                      else np.zeros_like(t))
                for ch, key in _REFERENCE_KEYS.items()}

    def time(self, loop_rate_hz: float) -> np.ndarray:
        """Control-step instants ``k / loop_rate_hz`` for ``k < round(duration_s rate)``, s.

        Each instant is computed from its index (never accumulated), so it equals
        ``np.arange(n) / loop_rate_hz`` exactly; the run's end, `duration_s`, is excluded.
        """
        if not (np.isfinite(loop_rate_hz) and loop_rate_hz > 0):
            raise InputError(f"loop rate must be a positive number of Hz (got "
                             f"{loop_rate_hz!r})", field="loop_rate_hz")
        n = round(self.duration_s * loop_rate_hz)
        if n < 1:
            raise InputError(f"a {self.duration_s:g} s scenario at {loop_rate_hz:g} Hz has "
                             "no control step", field="loop_rate_hz")
        return np.arange(n) / loop_rate_hz

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> Scenario:
        """Validate a scenario document (the contents of a scenario file) into a `Scenario`.

        Raises
        ------
        InputError
            Naming the field path, e.g. ``signals.roll.amplitude_deg``.
        """
        return _scenario(doc, None, None)


def _scenario(doc, path: Path | None, root) -> Scenario:
    if not isinstance(doc, Mapping):
        raise InputError("expected a YAML mapping of scenario fields", file=path)
    spec = validate(_ScenarioFile, dict(doc), file=path, root=root,
                    describe_error=lambda err: _describe(err, doc))
    signals = {ch: getattr(spec.signals, ch) for ch in CHANNELS
               if getattr(spec.signals, ch) is not None}
    for ch, sig in signals.items():
        try:  # the preset functions own the checks across parameters (t1_s after t0_s ...)
            sig.evaluate(np.zeros(1))
        except InputError as exc:
            loc = ("signals", ch) + ((sig.file_field(exc.field),) if exc.field else ())
            raise InputError(exc.message, file=path, line=line_of(root, loc),
                             field=field_path(loc)) from None
    problem = _mismatch(spec, signals)
    if problem is not None:
        message, loc = problem
        raise InputError(message, file=path, line=line_of(root, loc), field=field_path(loc))
    return Scenario(name=spec.name, duration_s=spec.duration_s, plant=spec.plant,
                    axis=spec.axis, signals=MappingProxyType(signals),
                    description=spec.description, disturbance=spec.disturbance)


def _describe(err, doc) -> tuple[str, tuple]:
    """Message and location of a pydantic error, in the file's terms."""
    loc = tuple(err["loc"])
    if len(loc) >= 3 and loc[0] == "signals" and loc[2] in PRESETS:
        loc = loc[:2] + loc[3:]  # drop the union's tag: signals.roll.step.x -> signals.roll.x
    known = ", ".join(PRESETS)
    if err["type"] == "union_tag_invalid":
        return (f"unknown signal type {err['input'].get('type')!r} (known types: {known})",
                loc + ("type",))
    if err["type"] == "union_tag_not_found":
        return f"a signal needs a type (one of: {known})", loc + ("type",)
    if err["type"] == "extra_forbidden" and loc[:1] == ("signals",):
        if len(loc) == 2:
            return f"unknown channel (channels: {', '.join(CHANNELS)})", loc
        if len(loc) == 3:  # a field the signal type does not have: list the ones it has
            kinds = _METRE_KINDS if loc[1] == "altitude" else _ANGLE_KINDS
            kind = kinds[doc["signals"][loc[1]]["type"]]
            names = [f.alias or n for n, f in kind.model_fields.items() if n != "type"]
            kind_name = kind.__name__[:-len(kind.unit)].lower()
            return (f"unknown field for a {kind_name} on {loc[1]} (its fields: "
                    f"{', '.join(names)})", loc)
    if err["type"] in ("model_type", "model_attributes_type"):
        return f"expected a mapping of fields (got {err['input']!r})", loc
    return error_message(err), loc


def _mismatch(spec: _ScenarioFile, signals: dict) -> tuple[str, tuple] | None:
    """A plant/axis/signals combination that would not do what the file says, or None."""
    if spec.plant == "axis" and spec.axis is None:
        return "an axis scenario needs its axis (roll, pitch, yaw or vertical)", ("axis",)
    if spec.plant == "stand" and spec.axis not in (None, "roll", "pitch"):
        return "a stand turns about roll or pitch only", ("axis",)
    if spec.axis is not None and _AXIS_CHANNEL[spec.axis] not in signals:
        return (f"a {spec.axis} scenario needs a signal on "
                f"'{_AXIS_CHANNEL[spec.axis]}'", ("signals",))
    if spec.plant in ("axis", "stand") and spec.axis is not None:
        extra = [ch for ch in signals if ch != _AXIS_CHANNEL[spec.axis]]
        if extra:
            return (f"this {spec.plant} scenario on {spec.axis} follows only the "
                    f"'{_AXIS_CHANNEL[spec.axis]}' signal; this one would be ignored",
                    ("signals", extra[0]))
    return None


# --- files and builtins ---------------------------------------------------------------

def _builtin_folder() -> Path:
    return Path(str(resources.files("rotortune") / "data" / "scenarios"))


def builtin_scenarios() -> list[str]:
    """Names of the builtin scenarios, sorted."""
    return sorted(p.stem for p in _builtin_folder().glob("*.yaml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario file, or a builtin scenario by name.

    Parameters
    ----------
    name_or_path : str or Path
        A builtin name (see `builtin_scenarios`) or the path of a YAML scenario file. A
        builtin name wins unless a file of that exact name exists.

    Raises
    ------
    InputError
        Naming the file, the field path (e.g. ``signals.roll.amplitude_deg``), its line, and
        what was expected; for an unknown name, listing the builtins.
    """
    path = Path(name_or_path)
    if str(name_or_path) in builtin_scenarios() and not path.exists():
        path = _builtin_folder() / f"{name_or_path}.yaml"
    doc, root = read_yaml(path, "no such scenario file or builtin scenario (builtins: "
                                f"{', '.join(builtin_scenarios())})")
    return _scenario(doc, path, root)
