"""One live manual-tuning session: the gains as the firmware names them, one kernel run each.

A `Session` holds a vehicle, a scenario and the gains being tuned, with everything a run
needs prepared once (compiled vehicle, reference, options, noise draws, the gains vector),
so a change of one gain costs one kernel run. It knows nothing of the web: the server
(`rotortune.ui.server`) drives it, and a notebook can too.

Examples
--------
>>> s = Session("kruk", structure="px4", scenario="roll-step", duration_s=2.0)
>>> c = s.control("MC_ROLLRATE_P")
>>> c.loop, c.minimum, c.maximum
('roll', 0.01, 0.5)
>>> s.set("MC_ROLLRATE_P", 0.2).stable
True
>>> s.set("MC_ROLLRATE_P", 0.9)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
rotortune.core.errors.InputError: ...: 0.9 is outside its documented range 0.01 .. 0.5
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import yaml

from rotortune._version import __version__
from rotortune.airframe.vehicle import Controller, Vehicle, load_vehicle
from rotortune.control.gains import resolve_controller
from rotortune.control.layout import G_D, G_FF, G_I, G_MID, G_OUTER, G_P, LOOPS, N_GAIN
from rotortune.control.structures import AP_ACCZ_SCALE, AP_LOOPS, PX4_LOOPS, firmware_params
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.core.firmware_params import defaults, documented
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.export import export
from rotortune.sim.channels import PLANT_AXES
from rotortune.sim.run import (
    compiled,
    hover_state,
    noise_draws,
    noise_sd,
    run_setup,
    run_trajectory,
)
from rotortune.sim.signals import Scenario, builtin_scenarios, load_scenario
from rotortune.sim.trajectory import Trajectory
from rotortune.tuning.procedure import (
    TuneResult,
    all_margins,
    controller_from_vector,
    starting_gains,
    tune,
)

_INDEX = {"outer": G_OUTER, "mid": G_MID, "p": G_P, "i": G_I, "d": G_D, "ff": G_FF}
#: a cascade gain has no firmware to document its range: 0 to this many times its start
CASCADE_SPAN = 10.0


@dataclass(frozen=True)
class Control:
    """One slider: a gain by the name the user types into the firmware (or the cascade's
    ``loop.part.gain``), its loop, its range and the kernel vector entry it drives."""

    name: str
    loop: str
    key: str  # outer, mid, p, i, d, ff
    minimum: float
    maximum: float
    start: float
    index: int  # into the gains vector
    scale: float  # vector entry = scale * value (PX4's K, AC_PosControl's cm)
    unit: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


def _cascade_name(loop: str, key: str) -> str:
    part = ("altitude" if key == "outer" else "velocity") if loop == "vertical" else \
        ("angle" if key == "outer" else "rate")
    return f"{loop}.{part}.{'p' if key == 'outer' else key}"


class TuneCancelled(Exception):
    """Raised from an auto-tune's progress callback to stop it; the gains stay as they were."""


class Session:
    """Gains being tuned by hand on one vehicle and scenario.

    Parameters
    ----------
    vehicle : Vehicle, path or bundled name
    gains : a gains file (or any form `rotortune.control.gains.resolve_controller` takes);
        default the vehicle file's controller
    structure : {"cascade", "px4", "ardupilot"}; default the gains' structure. Another
        structure than the gains' starts from that firmware's defaults with the parameters
        derived for the vehicle (as ``rotortune tune --structure`` does)
    scenario : builtin scenario name or scenario file
    plant : {"axis", "stand", "full"}; default the scenario's, else axis
    duration_s : length of the run (default the scenario's)
    seed : noise seed (the same for every run: differences are the gains')
    compare : other gains (e.g. a tuned gains file, in any structure) drawn as a second
        ghost trace; None for none
    """

    def __init__(self, vehicle, gains=None, *, structure: str | None = None,
                 scenario: str | Path = "roll-step", plant: str | None = None,
                 duration_s: float | None = 5.0, seed: int = 0, compare=None) -> None:
        self.vehicle: Vehicle = load_vehicle(vehicle) if isinstance(vehicle, (str, Path)) \
            else vehicle
        self.seed = seed
        ctl = resolve_controller(self.vehicle, gains)
        if ctl.structure in ("pid", "discrete"):
            raise InputError(f"structure {ctl.structure} is a rig's own law: the live page "
                             "tunes the cascade, px4 or ardupilot structures", parameter="gains")
        if structure is not None and structure != ctl.structure:
            ctl = controller_from_vector(starting_gains(self.vehicle, structure), None)
        self.structure = ctl.structure
        self.start_controller = ctl
        self.controls = self._controls(ctl)
        self._by_name = {c.name: c for c in self.controls}
        self.values = {c.name: c.start for c in self.controls}
        self._g0 = gains_vector(ctl, self.vehicle)
        self.gains = self._g0.copy()
        self._g_compare = None if compare is None else \
            gains_vector(resolve_controller(self.vehicle, compare), self.vehicle)
        self.compare_name = None if compare is None else str(compare)
        self._sources: dict[str, str | Path | Scenario] = {}  # listed name -> file or object
        self.set_scenario(scenario, plant, duration_s)

    # -- controls -------------------------------------------------------------------------
    def _controls(self, ctl: Controller) -> list[Control]:
        out = []
        if self.structure == "cascade":
            g = gains_vector(ctl, self.vehicle)
            for k, loop in enumerate(LOOPS):
                for key in ("outer", "p", "i", "d"):
                    start = float(g[k * N_GAIN + _INDEX[key]])
                    top = CASCADE_SPAN * start if start > 0 else 1.0
                    out.append(Control(_cascade_name(loop, key), loop, key, 0.0, top, start,
                                       k * N_GAIN + _INDEX[key], 1.0))
            return out
        table = PX4_LOOPS if self.structure == "px4" else AP_LOOPS
        params = {**defaults(self.structure), **(ctl.params or {})}
        for k, loop in enumerate(LOOPS):
            names = table[loop]
            scale = 1.0
            if "k" in names:
                scale = params[names["k"]]
            elif self.structure == "ardupilot" and loop == "vertical":
                scale = AP_ACCZ_SCALE
            for key in ("outer", "mid", "p", "i", "d", "ff"):
                if key not in names:
                    continue
                s = documented(self.structure, names[key])
                lo = 0.0 if s.min is None else float(s.min)
                hi = float(s.max) if s.max is not None else max(10.0 * params[names[key]], 1.0)
                out.append(Control(names[key], loop, key, lo, hi, float(params[names[key]]),
                                   k * N_GAIN + _INDEX[key],
                                   scale if key in ("p", "i", "d") else 1.0, s.unit or ""))
        return out

    def control(self, name: str) -> Control:
        """The control of a gain by name; an error naming the valid names otherwise."""
        try:
            return self._by_name[name]
        except KeyError:
            raise InputError(f"'{name}' is not a gain of the {self.structure} structure "
                             f"(e.g. {', '.join(c.name for c in self.controls[:4])})",
                             field="name") from None

    def check(self, name: str, value: float) -> Control:
        """The control of `name` when `value` is a finite number within its range; an
        `InputError` naming the range otherwise (the gains are left as they were)."""
        c = self.control(name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{value!r} is not a finite number", field=name)
        if not c.minimum <= value <= c.maximum:
            where = "documented range" if self.structure != "cascade" else \
                f"range (0 to {CASCADE_SPAN:g}x its start)"
            raise InputError(f"{value:g} is outside its {where} {c.minimum:g} .. "
                             f"{c.maximum:g}", field=name)
        return c

    def set(self, name: str, value: float) -> Trajectory:
        """Set one gain (checked against its range) and run the scenario."""
        c = self.check(name, value)
        self.values[name] = float(value)
        self.gains[c.index] = c.scale * float(value)
        return self.run()

    def reset(self) -> Trajectory:
        """Back to the starting gains; runs the scenario."""
        self.values = {c.name: c.start for c in self.controls}
        self.gains = self._g0.copy()
        return self.run()

    # -- runs -----------------------------------------------------------------------------
    def set_scenario(self, scenario, plant: str | None = None,
                     duration_s: float | None = 5.0) -> None:
        """Prepare the arrays of a scenario once (reference, options, noise, initial state)
        and run the starting gains on it (the ghost trace), and the compared gains."""
        builtins = builtin_scenarios()
        source = self._sources.get(scenario, scenario) if isinstance(scenario, str) \
            else scenario
        if isinstance(source, (str, Path)):
            sc = load_scenario(source)
            builtin = str(source) in builtins and not Path(source).exists()
            # a scenario file is read again when chosen again
            key = str(source) if builtin or sc.name in builtins else sc.name
        else:
            sc = source
            key = sc.name if sc.name not in builtins else f"{sc.name} (given)"
        self.duration_s = duration_s
        opts = SimOptions()
        _, sc, cv, plant_name, t, ref, options = run_setup(
            self.vehicle, sc, plant=plant, options=opts, duration_s=duration_s)
        self.scenario, self.plant, self.time, self.reference = sc, plant_name, t, ref
        self.scenario_key = key
        if key not in builtins:
            self._sources[key] = source
        self._options = options
        self._draws = noise_draws(self.seed, len(t))
        self._sd = noise_sd(cv, plant_name, opts)
        self._state0 = hover_state(ref)
        self.axis = sc.axis if sc.axis in PLANT_AXES[plant_name] else PLANT_AXES[plant_name][0]
        self.start_run = self._run(self._g0)
        self.compare_run = None if self._g_compare is None else self._run(self._g_compare)

    def scenarios(self) -> list[str]:
        """The scenarios to choose from by name (`set_scenario` takes each): the builtins,
        then the scenario files (and objects) this session has run, by their names (by
        path where a name is a builtin's)."""
        return builtin_scenarios() + list(self._sources)

    def _run(self, g: np.ndarray) -> Trajectory:
        return run_trajectory(self.vehicle, self.plant, self.time, self.reference, g,
                              self._options, self._draws, self._sd, self._state0,
                              scenario=self.scenario.name, seed=self.seed)

    def run(self) -> Trajectory:
        """One kernel run of the current gains on the prepared scenario."""
        return self._run(self.gains)

    def autotune(self, loop: str, *, budget: int = 3, progress=None) -> TuneResult:
        """Tune one loop from the current gains (`rotortune.tuning.procedure.tune`: its axis
        stages, rate then angle, over the cautious robust set) and take the result.

        Parameters
        ----------
        loop : roll, pitch, yaw or vertical
        budget : generations of the search per stage
        progress : called with (stage, generation, best cost); raising `TuneCancelled`
            from it stops the search and leaves the gains as they were
        """
        if loop not in LOOPS:
            raise InputError(f"'{loop}' is not a loop ({', '.join(LOOPS)})", field="loop")
        result = tune(self.vehicle, stages="axis", loops=(loop,), budget=int(budget),
                      seed=self.seed, start=self.controller(), structure=self.structure,
                      progress=progress)
        ctl = result.controller
        for c in self.controls:
            if c.loop != loop:
                continue
            if self.structure == "cascade":
                _, part, gain = c.name.split(".")
                value = float(getattr(getattr(getattr(ctl, loop), part), gain) or 0.0)
            else:
                value = float((ctl.params or {})[c.name])
            # the tuner's bounds are the documented ranges in kernel units: back in the
            # firmware's a last-digit rounding may fall just outside
            value = min(max(value, c.minimum), c.maximum)
            self.values[c.name] = value
            self.gains[c.index] = c.scale * value
        return result

    def margins(self, gains: np.ndarray | None = None) -> dict:
        """Every loop's inner and outer GM / PM / delay margin, worst over the battery and
        the cautious robust set (what ``rotortune tune`` reports), with pass/fail; of
        `gains` (a vector) when given, else of the current gains."""
        return all_margins(self.vehicle, self.gains if gains is None else gains)

    @property
    def idle_duty(self) -> float:
        """The lowest idle duty of the vehicle's motors (the line under the duties)."""
        idle = np.asarray(compiled(self.vehicle).idle_duty, float)
        return float(idle.min()) if idle.size else 0.0

    # -- files ----------------------------------------------------------------------------
    def controller(self) -> Controller:
        """The current gains as a `Controller` (what a gains file holds)."""
        if self.structure == "cascade":
            doc = self.start_controller.model_dump(exclude_none=True)
            for c in self.controls:
                loop, part, gain = c.name.split(".")
                doc.setdefault(loop, {}).setdefault(part, {})[gain] = self.values[c.name]
            return Controller.model_validate(doc)
        template = dict(self.start_controller.params or {})
        params = firmware_params(self.structure, self.gains, template)
        params.update(self.values)  # the user's numbers exactly, not divided back from K * P
        return Controller(structure=self.structure, params=params)

    def save(self, path: str | Path) -> Path:
        """Write the gains file (atomically): the ``controller:`` section, which
        ``rotortune sim --gains``, ``tune --gains`` and ``export`` read, and where it came
        from."""
        vehicle = self.vehicle
        doc = {"controller": self.controller().model_dump(exclude_none=True),
               "provenance": {
                   "rotortune": __version__,
                   "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                   "vehicle": {"name": vehicle.name, "file": str(vehicle.path)},
                   "tuned": "by hand (rotortune ui)",
                   "scenario": self.scenario.name}}
        text = ("# rotortune gains, tuned by hand in rotortune ui: the controller section can "
                "be pasted into the vehicle file\n" + yaml.safe_dump(doc, sort_keys=False))
        return write_text_atomic(path, text)

    def export(self, gains_path: str | Path, out: str | Path | None = None):
        """Save the gains file and write the firmware parameter file from it
        (`rotortune.export.export`, as ``rotortune export`` does); the cascade has none."""

        if self.structure == "cascade":
            raise InputError("the cascade's gains (SI torques) have no firmware parameter "
                             "file: start with --structure px4 or ardupilot", field="export")
        self.save(gains_path)
        return export(gains_path, self.structure, vehicle=self.vehicle, out=out)
