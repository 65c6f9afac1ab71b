"""One motor failing in hover, simulated with the gains that will fly.

The static analysis (`rotortune.airframe.failure`) says whether the vehicle *can* still
hover with a motor out; this says what the controller does when it happens: the full plant
hovering, at full and at empty battery, the motor's output dead from `FAIL_AT_S` on (its duty 0
whatever the mixer asks, the rotor spinning down with the motor lag; the controller is not
told), then `AFTER_S` seconds more. The outcome per case: whether it stays upright (the run
never diverged and its tilt stayed below `UPRIGHT_TILT_DEG`), whether it is level again at
the end (tilt over the last second below `LEVEL_TILT_DEG`), the largest tilt and the tilt at
the end, the height lost, the descent rate at the end, how much it yawed (the heading turned,
the yaw rate at the end), and whether it *survives* (`survival`): upright, level again, less
than `MAX_HEIGHT_LOST_M` lost, descending slower than `MAX_DESCENT_M_S` at the end and the
run's verdict stable. A case that does not survive says why; when the others can hold the
weight (the static analysis) while the mixer stayed saturated and lifted less, the firmware
mixer's desaturation took the collective (not told of the failure, it keeps the attitude
demand by lowering the collective), and the reason names it.

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> r = hover_failure(load_vehicle("kruk"), None, 2)  # front-right, the vehicle file's gains
>>> r["upright"], r["level_at_end"], round(r["max_tilt_deg"]), round(r["end_tilt_deg"])
(True, False, 29, 22)
>>> r["survives"], r["reasons"][0]
(False, 'not level again: tilted 22 deg over the last second (level: below 5)')

It stays upright but not level: the cascade's rate integrators are limited to 2 N·m
(``i_limit``), less than the torque the dead motor leaves unbalanced, so a tilt remains.
"""
from __future__ import annotations

import numpy as np

from rotortune.airframe.failure import ROTORS, failure_cases, failure_summary
from rotortune.airframe.vehicle import Vehicle
from rotortune.control.gains import resolve_controller
from rotortune.core.errors import InputError
from rotortune.core.units import G0
from rotortune.dynamics.compile import SimOptions
from rotortune.sim.run import simulate
from rotortune.sim.signals import Scenario
from rotortune.sim.verdict import STABLE

#: the motor dies this long into the hover
FAIL_AT_S = 1.0
#: and the run goes on this long after it
AFTER_S = 5.0
#: upright: the tilt (angle of the body's z axis from the vertical) stays below this
UPRIGHT_TILT_DEG = 30.0
#: level again: the tilt over the last second is below this (held at a larger one, the
#: vehicle accelerates sideways: g tan(tilt))
LEVEL_TILT_DEG = 5.0
#: survived: the height lost after the failure (over the run) is below this, m
MAX_HEIGHT_LOST_M = 3.0
#: survived: the mean descent rate over the last second is below this, m/s
MAX_DESCENT_M_S = 0.5
#: each structure's mixer, as a reason names it when its desaturation takes the collective
MIXERS = {"px4": "PX4's mixer desaturation (ControlAllocationSequentialDesaturation, airmode "
                 "off: it lowers only the collective)",
          "ardupilot": "ArduCopter's mixer (AP_MotorsMatrix: roll and pitch first, the "
                       "throttle adjusted last)",
          "cascade": "the mixer's allocation (the attitude demand first, the collective moved "
                     "to keep every unit in range)"}
# a mixer saturated longer than this share of the time after the failure is a reason given;
# a live motor at this duty or above counts as at full; lifting less than _SHORT of the
# weight on average over the 5 s sinks the vehicle by metres (1 %: 1.2 m)
_SATURATED, _FULL_DUTY, _SHORT = 0.5, 0.99, 0.99


def _hover(duration_s: float) -> Scenario:
    return Scenario.from_dict({"name": "hover, one motor failing", "duration_s": duration_s,
                               "plant": "full", "signals": {}})


def height_outcome(time_s: np.ndarray, altitude_m: np.ndarray, fail_at_s: float
                   ) -> tuple[float | None, float | None]:
    """(height lost, descent rate at the end) of a run with a failure at `fail_at_s`.

    Parameters
    ----------
    time_s : (n,) s
    altitude_m : (n,) m, up
    fail_at_s : s, when the motor died

    Returns
    -------
    tuple
        The height lost [m]: the altitude at the failure less the lowest after it (None
        without a sample after it); the descent rate at the end [m/s, down positive]: the
        altitude lost over the last second over its duration (None over less than a step).

    Examples
    --------
    >>> t = np.arange(0.0, 6.0 + 1e-9, 0.01)
    >>> alt = -np.clip(t - 1.0, 0.0, None) * 0.6  # sinking at 0.6 m/s from 1 s on
    >>> [round(x, 3) for x in height_outcome(t, alt, 1.0)]
    [3.0, 0.6]
    """
    after = time_s >= fail_at_s
    if not after.any():
        return None, None
    lost = float(altitude_m[after][0] - altitude_m[after].min())
    i = int(np.flatnonzero(time_s >= time_s[-1] - 1.0)[0])
    span = float(time_s[-1] - time_s[i])
    return lost, (float(altitude_m[i] - altitude_m[-1]) / span if span > 0 else None)


def survival(outcome: dict, *, max_height_lost_m: float = MAX_HEIGHT_LOST_M,
             max_descent_m_s: float = MAX_DESCENT_M_S) -> tuple[bool, list[str]]:
    """Whether a `hover_failure` outcome is survived, and if not why.

    Survived: upright, level again, less than `max_height_lost_m` lost over the run,
    descending slower than `max_descent_m_s` at the end, and the run's status stable.

    Parameters
    ----------
    outcome : dict
        ``upright``, ``level_at_end``, ``status``, ``max_tilt_deg``, ``end_tilt_deg``,
        ``height_lost_m``, ``descent_end_m_s``; optional ``run_reasons`` (the verdict's) and
        ``mixer`` (`hover_failure`'s: saturation and whether its desaturation took the
        collective).
    max_height_lost_m : float
        Height the vehicle may lose after the failure, m (default `MAX_HEIGHT_LOST_M`, 3).
    max_descent_m_s : float
        Descent rate it may still have at the end (the last second), m/s (default
        `MAX_DESCENT_M_S`, 0.5).

    Returns
    -------
    tuple
        (survives, the reasons it does not: empty when it does).

    Examples
    --------
    >>> ok = {"upright": True, "level_at_end": True, "status": "stable", "max_tilt_deg": 12.0,
    ...       "end_tilt_deg": 1.0, "height_lost_m": 3.1, "descent_end_m_s": 0.2}
    >>> survival(ok)
    (False, ['height lost 3.1 m (at most 3 m)'])
    >>> survival(ok, max_height_lost_m=5.0)
    (True, [])
    """
    why: list[str] = []
    lost, descent = outcome.get("height_lost_m"), outcome.get("descent_end_m_s")
    if lost is None or not lost < max_height_lost_m:
        why.append("height lost " + ("unknown" if lost is None else f"{lost:.1f} m")
                   + f" (at most {max_height_lost_m:g} m)")
    if descent is None or not descent < max_descent_m_s:
        why.append("descending " + ("at an unknown rate" if descent is None
                                    else f"at {descent:.1f} m/s") + " at the end "
                   f"(at most {max_descent_m_s:g} m/s)")
    sinking = bool(why)
    if not outcome.get("upright"):
        tilt = outcome.get("max_tilt_deg")
        why.append(f"tipped: tilted {tilt:.0f} deg (upright: below {UPRIGHT_TILT_DEG:g})"
                   if tilt is not None else "not upright: the run diverged")
    if not outcome.get("level_at_end"):
        tilt = outcome.get("end_tilt_deg")
        why.append(f"not level again: tilted {tilt:.0f} deg over the last second (level: "
                   f"below {LEVEL_TILT_DEG:g})" if tilt is not None else "not level again")
    status = outcome.get("status")
    if status != STABLE:
        run = "; ".join(outcome.get("run_reasons") or [])
        why.append(f"the run is {status}" + (f" ({run})" if run else ""))
    mixer = outcome.get("mixer") or {}
    if sinking and mixer.get("hovers") is False:
        why.append("the remaining motors cannot hold the weight at this battery (the static "
                   "analysis: no hover, not even yawing)")
    if why and (mixer.get("saturated_fraction") or 0.0) > _SATURATED:
        why.append(_mixer_reason(mixer, sinking))
    return not why, why


def _mixer_reason(m: dict, sinking: bool) -> str:
    share = f"saturated {100.0 * m['saturated_fraction']:.0f} % of the time after the failure"
    if not (sinking and m.get("takes_collective")):
        return "the mixer " + share
    return (f"{m['name']} took the collective: the remaining motors can hold the weight (the "
            f"static analysis), yet the mixer, {share}, lifted {m['mean_lift_n']:.1f} N on "
            f"average against a weight of {m['weight_n']:.1f} N (the live motors at full duty "
            f"{100.0 * m['live_at_full_fraction']:.0f} % of that time, highest duty "
            f"{m['live_duty_max']:.2f}): not told of the failure, it gives the attitude "
            "demand precedence over the collective")


def _mixer(tr, structure: str, motor: int, after: np.ndarray, tilt_deg: np.ndarray,
           weight_n: float, hovers: bool) -> dict:
    """The mixer after the failure: how long saturated, the live motors' duty, the lift
    (thrust along the vertical) against the weight, and whether its desaturation took the
    collective: saturated most of the time and lifting less than the weight (by more than
    1 % on average) while the remaining motors can hold it (`hovers`, the static analysis)."""
    live = np.delete(tr.duty[after], motor, axis=1)
    sat = float(np.mean(tr.saturated[after])) if after.any() else 0.0
    at_full = float(np.mean(np.any(live >= _FULL_DUTY, axis=1))) if live.size else 0.0
    lift = float(np.mean(tr.thrust[after].sum(axis=1) * np.cos(np.radians(tilt_deg[after])))
                 ) if after.any() else 0.0
    return {"name": MIXERS.get(structure, f"the {structure} mixer"), "saturated_fraction": sat,
            "live_at_full_fraction": at_full,
            "live_duty_max": float(live.max()) if live.size else None,
            "mean_lift_n": lift, "weight_n": weight_n, "hovers": bool(hovers),
            "takes_collective": bool(hovers and sat > _SATURATED and lift < _SHORT * weight_n)}


def _hovers(vehicle: Vehicle, motor: int, battery: str) -> bool:
    """The static analysis: can the others hold the weight (roll and pitch balanced, yaw
    free) with motor output `motor` out, at this battery."""
    for u in vehicle.units:
        if motor in u.spec.motors:
            rotor = ROTORS[list(u.spec.motors).index(motor)] if u.kind == "coaxial" else None
            (case,) = failure_cases(vehicle, u.name, rotor)
            return bool(getattr(case, battery).hover_yawing)
    raise InputError(f"no motor output {motor} (outputs: "
                     f"{', '.join(str(m) for u in vehicle.units for m in u.spec.motors)})",
                     field="motor")


def hover_failure(vehicle: Vehicle, gains, motor: int, *, battery: str = "full",
                  seed: int = 0, fail_at_s: float = FAIL_AT_S, after_s: float = AFTER_S,
                  max_height_lost_m: float = MAX_HEIGHT_LOST_M,
                  max_descent_m_s: float = MAX_DESCENT_M_S, hovers: bool | None = None
                  ) -> dict:
    """Simulate motor output `motor` failing in hover with `gains` (as `simulate` takes them;
    None: the vehicle file's) at the ``full`` or ``empty`` battery, and judge whether it
    survives (`survival`, with `max_height_lost_m` [m] and `max_descent_m_s` [m/s]).
    `hovers`: whether the others can hold the weight with this motor out at this battery
    (the static analysis' ``hover_yawing``; None: computed), for the reason a sinking case
    gives.

    Returns
    -------
    dict
        ``motor``, ``battery``, ``voltage_v``, ``survives`` and ``reasons`` (why not;
        empty when it survives), ``upright``, ``level_at_end``, ``status`` (the run's
        verdict: stable, diverged, ...) and ``run_reasons``, ``max_tilt_deg``,
        ``end_tilt_deg``, ``height_lost_m``, ``descent_end_m_s`` (m/s, down positive, over
        the last second), ``yaw_turned_deg`` and ``yaw_rate_end_deg_s`` (after the failure;
        None past a divergence), ``mixer`` (after the failure: ``saturated_fraction``,
        ``live_at_full_fraction``, ``live_duty_max``, ``mean_lift_n``, ``weight_n``,
        ``hovers``, ``takes_collective``, ``name``), ``steps``.
    """
    controller = resolve_controller(vehicle, gains)
    bat = vehicle.spec.battery
    volts = {"full": bat.voltage_full_v, "empty": bat.voltage_empty_v}[battery]
    if hovers is None:
        hovers = _hovers(vehicle, int(motor), battery)
    opts = SimOptions(voltage_v=volts, motor_failure=(int(motor), fail_at_s))
    tr = simulate(vehicle, _hover(fail_at_s + after_s), controller, plant="full", seed=seed,
                  options=opts)
    after = tr.time >= fail_at_s
    # the angle of the body's z axis from the vertical, every step
    tilt = np.degrees(np.arccos(np.clip(np.cos(tr.true["roll_rad"])
                                        * np.cos(tr.true["pitch_rad"]), -1.0, 1.0)))
    finished = tr.stable and tr.steps == tr.planned_steps
    max_tilt = float(tilt[after].max()) if after.any() else None
    yaw = np.unwrap(tr.true["yaw_rad"][after]) if after.any() else np.zeros(0)
    end_tilt = float(tilt[tr.time >= tr.time[-1] - 1.0].max()) if finished else None
    lost, descent = height_outcome(tr.time, tr.true["altitude_m"], fail_at_s)
    out = {"motor": int(motor), "battery": battery, "voltage_v": volts,
           "upright": bool(finished and max_tilt is not None
                           and max_tilt < UPRIGHT_TILT_DEG),
           "level_at_end": bool(end_tilt is not None and end_tilt < LEVEL_TILT_DEG),
           "status": "diverged" if not finished else tr.verdict.status,
           "run_reasons": list(tr.verdict.reasons) if finished else [],
           "max_tilt_deg": max_tilt, "end_tilt_deg": end_tilt,
           "height_lost_m": lost, "descent_end_m_s": descent if finished else None,
           "yaw_turned_deg": float(np.degrees(yaw[-1] - yaw[0])) if finished and len(yaw)
           else None,
           "yaw_rate_end_deg_s": float(np.degrees(tr.true["yaw_rate_rad_s"][-1]))
           if finished else None,
           "mixer": _mixer(tr, controller.structure, int(motor), after, tilt,
                           vehicle.mass_kg * G0, hovers),
           "steps": int(tr.steps)}
    out["survives"], out["reasons"] = survival(out, max_height_lost_m=max_height_lost_m,
                                               max_descent_m_s=max_descent_m_s)
    return out


def failure_report(vehicle: Vehicle, gains=None, *, unit: str | None = None,
                   rotor: str | None = None, seed: int = 0,
                   max_height_lost_m: float = MAX_HEIGHT_LOST_M,
                   max_descent_m_s: float = MAX_DESCENT_M_S) -> dict:
    """`rotortune.airframe.failure.failure_summary` with each case simulated in hover at
    full and empty battery (`hover_failure`) under ``simulation``, each with whether it
    ``survives`` (`survival`: at most `max_height_lost_m` lost [m, default 3], descending
    slower than `max_descent_m_s` at the end [m/s, default 0.5], upright, level again, the
    run stable), those bounds under ``survival``, and what the simulation assumed; `gains`
    as `simulate` takes them (None: the vehicle file's)."""
    out = failure_summary(vehicle, unit=unit, rotor=rotor)
    controller = resolve_controller(vehicle, gains)  # a gains file read once, not per case
    for case in out["cases"]:
        case["simulation"] = {b: hover_failure(vehicle, controller, case["motor"], battery=b,
                                               seed=seed, max_height_lost_m=max_height_lost_m,
                                               max_descent_m_s=max_descent_m_s,
                                               hovers=case[f"battery_{b}"]["hover_yawing"])
                              for b in ("full", "empty")}
    out["gains"] = None if gains is None else str(gains)
    out["survival"] = {"max_height_lost_m": max_height_lost_m,
                       "max_descent_m_s": max_descent_m_s}
    out["assumptions"] = list(out["assumptions"]) + [
        f"simulated: hovering, the motor's output dead {FAIL_AT_S:g} s in (duty 0, the rotor "
        f"spinning down with the motor lag; the controller is not told), {AFTER_S:g} s more; "
        f"upright: never diverged and tilted less than {UPRIGHT_TILT_DEG:g} deg; level again: "
        f"tilted less than {LEVEL_TILT_DEG:g} deg over the last second (held at a larger tilt "
        "the vehicle accelerates sideways, which this plant, without horizontal motion, does "
        f"not show); survives: upright, level again, less than {max_height_lost_m:g} m lost "
        f"over the run, descending slower than {max_descent_m_s:g} m/s over the last second, "
        "and the run's verdict stable"]
    return out


def failure_counts(report: dict) -> dict:
    """Of a `failure_report`: how many single-motor failures were simulated, and in how many
    the vehicle survived (``survives``), stayed upright and ended level at both battery
    levels; with the bounds survival was judged by (None for a report without them)."""
    cases = report.get("cases") or []

    def both(key):
        return sum(all((c.get("simulation") or {}).get(b, {}).get(key) is True
                       for b in ("full", "empty")) for c in cases)

    bounds = report.get("survival") or {}
    return {"cases": len(cases), "survives": both("survives"), "upright": both("upright"),
            "level_at_end": both("level_at_end"),
            "max_height_lost_m": bounds.get("max_height_lost_m"),
            "max_descent_m_s": bounds.get("max_descent_m_s")}


__all__ = ["AFTER_S", "FAIL_AT_S", "LEVEL_TILT_DEG", "MAX_DESCENT_M_S", "MAX_HEIGHT_LOST_M",
           "MIXERS", "UPRIGHT_TILT_DEG", "failure_counts", "failure_report", "height_outcome",
           "hover_failure", "survival"]
