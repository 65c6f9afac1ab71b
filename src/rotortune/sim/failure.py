"""One motor failing in hover, simulated with the gains that will fly.

The static analysis (`rotortune.airframe.failure`) says whether the vehicle *can* still
hover with a motor out; this says what the controller does when it happens: the full plant
hovering, at full and at empty battery, the motor's output dead from `FAIL_AT_S` on (its duty 0
whatever the mixer asks, the rotor spinning down with the motor lag; the controller is not
told), then `AFTER_S` seconds more. The outcome per case: whether it stays upright (the run
never diverged and its tilt stayed below `UPRIGHT_TILT_DEG`), whether it is level again at
the end (tilt over the last second below `LEVEL_TILT_DEG`), the largest tilt and the tilt at
the end, the height lost, and how much it yawed (the heading turned, the yaw rate at the
end).

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> r = hover_failure(load_vehicle("kruk"), None, 2)  # front-right, the vehicle file's gains
>>> r["upright"], r["level_at_end"], round(r["max_tilt_deg"]), round(r["end_tilt_deg"])
(True, False, 29, 22)

It stays upright but not level: the cascade's rate integrators are limited to 2 N·m
(``i_limit``), less than the torque the dead motor leaves unbalanced, so a tilt remains.
"""
from __future__ import annotations

import numpy as np

from rotortune.airframe.failure import failure_summary
from rotortune.airframe.vehicle import Vehicle
from rotortune.dynamics.compile import SimOptions
from rotortune.sim.run import simulate
from rotortune.sim.signals import Scenario

#: the motor dies this long into the hover
FAIL_AT_S = 1.0
#: and the run goes on this long after it
AFTER_S = 5.0
#: upright: the tilt (angle of the body's z axis from the vertical) stays below this
UPRIGHT_TILT_DEG = 30.0
#: level again: the tilt over the last second is below this (held at a larger one, the
#: vehicle accelerates sideways: g tan(tilt))
LEVEL_TILT_DEG = 5.0


def _hover(duration_s: float) -> Scenario:
    return Scenario.from_dict({"name": "hover, one motor failing", "duration_s": duration_s,
                               "plant": "full", "signals": {}})


def hover_failure(vehicle: Vehicle, gains, motor: int, *, battery: str = "full",
                  seed: int = 0, fail_at_s: float = FAIL_AT_S,
                  after_s: float = AFTER_S) -> dict:
    """Simulate motor output `motor` failing in hover with `gains` (as `simulate` takes them;
    None: the vehicle file's) at the ``full`` or ``empty`` battery.

    Returns
    -------
    dict
        ``motor``, ``battery``, ``upright``, ``level_at_end``, ``status`` (the run's
        verdict: stable, diverged, ...), ``max_tilt_deg``, ``end_tilt_deg``,
        ``height_lost_m``, ``yaw_turned_deg`` and ``yaw_rate_end_deg_s`` (after the
        failure; None past a divergence), ``steps``.
    """
    bat = vehicle.spec.battery
    volts = {"full": bat.voltage_full_v, "empty": bat.voltage_empty_v}[battery]
    opts = SimOptions(voltage_v=volts, motor_failure=(int(motor), fail_at_s))
    tr = simulate(vehicle, _hover(fail_at_s + after_s), gains, plant="full", seed=seed,
                  options=opts)
    after = tr.time >= fail_at_s
    # the angle of the body's z axis from the vertical, every step
    tilt = np.degrees(np.arccos(np.clip(np.cos(tr.true["roll_rad"])
                                        * np.cos(tr.true["pitch_rad"]), -1.0, 1.0)))
    finished = tr.stable and tr.steps == tr.planned_steps
    max_tilt = float(tilt[after].max()) if after.any() else None
    alt = tr.true["altitude_m"]
    yaw = np.unwrap(tr.true["yaw_rad"][after]) if after.any() else np.zeros(0)
    end_tilt = float(tilt[tr.time >= tr.time[-1] - 1.0].max()) if finished else None
    return {"motor": int(motor), "battery": battery, "voltage_v": volts,
            "upright": bool(finished and max_tilt is not None
                            and max_tilt < UPRIGHT_TILT_DEG),
            "level_at_end": bool(end_tilt is not None and end_tilt < LEVEL_TILT_DEG),
            "status": "diverged" if not finished else tr.verdict.status,
            "max_tilt_deg": max_tilt, "end_tilt_deg": end_tilt,
            "height_lost_m": float(alt[after][0] - alt[after].min()) if after.any() else None,
            "yaw_turned_deg": float(np.degrees(yaw[-1] - yaw[0])) if finished and len(yaw)
            else None,
            "yaw_rate_end_deg_s": float(np.degrees(tr.true["yaw_rate_rad_s"][-1]))
            if finished else None,
            "steps": int(tr.steps)}


def failure_report(vehicle: Vehicle, gains=None, *, unit: str | None = None,
                   rotor: str | None = None, seed: int = 0) -> dict:
    """`rotortune.airframe.failure.failure_summary` with each case simulated in hover at
    full and empty battery (`hover_failure`) under ``simulation``, and what the simulation
    assumed; `gains` as `simulate` takes them (None: the vehicle file's)."""
    from rotortune.control.gains import resolve_controller

    out = failure_summary(vehicle, unit=unit, rotor=rotor)
    controller = resolve_controller(vehicle, gains)  # a gains file read once, not per case
    for case in out["cases"]:
        case["simulation"] = {b: hover_failure(vehicle, controller, case["motor"], battery=b,
                                               seed=seed) for b in ("full", "empty")}
    out["gains"] = None if gains is None else str(gains)
    out["assumptions"] = list(out["assumptions"]) + [
        f"simulated: hovering, the motor's output dead {FAIL_AT_S:g} s in (duty 0, the rotor "
        f"spinning down with the motor lag; the controller is not told), {AFTER_S:g} s more; "
        f"upright: never diverged and tilted less than {UPRIGHT_TILT_DEG:g} deg; level again: "
        f"tilted less than {LEVEL_TILT_DEG:g} deg over the last second (held at a larger tilt "
        "the vehicle accelerates sideways, which this plant, without horizontal motion, does "
        "not show)"]
    return out


def failure_counts(report: dict) -> dict:
    """Of a `failure_report`: how many single-motor failures were simulated, and in how many
    the vehicle stayed upright and ended level at both battery levels."""
    cases = report.get("cases") or []

    def both(key):
        return sum(all((c.get("simulation") or {}).get(b, {}).get(key) for b in ("full", "empty"))
                   for c in cases)

    return {"cases": len(cases), "upright": both("upright"), "level_at_end": both("level_at_end")}


__all__ = ["AFTER_S", "FAIL_AT_S", "LEVEL_TILT_DEG", "UPRIGHT_TILT_DEG", "failure_counts",
           "failure_report", "hover_failure"]
