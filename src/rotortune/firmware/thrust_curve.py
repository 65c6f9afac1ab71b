"""One global thrust curve for all of a vehicle's motors, and what it gets wrong per unit.

PX4 (``THR_MDL_FAC``) and ArduPilot (``MOT_THST_EXPO``, with battery compensation) apply the
same thrust curve to every motor. On a vehicle with different propulsion units that curve
cannot fit them all; `fit_thrust_curve` finds the value that fits them best together across
the battery range and reports the remaining error of every unit. `hover_throttle` solves the
firmware's own chain for the collective that carries the weight (MPC_THR_HOVER,
MOT_THST_HOVER).

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> kruk = load_vehicle("kruk")
>>> fit = fit_thrust_curve(kruk, "px4")  # commands from each motor's idle duty
>>> fit.parameter, round(fit.value, 3), round(fit.unclipped, 3), len(fit.voltages_v)
('THR_MDL_FAC', 0.641, 0.641, 5)
>>> [(u.unit, round(u.rms_pct, 2)) for u in fit.units[:3]]  # % of full thrust
[('front', 2.21), ('front-right', 1.85), ('rear-right', 1.85)]
>>> ap = fit_thrust_curve(kruk, "ardupilot")
>>> ap.parameter, round(ap.value, 3)
('MOT_THST_EXPO', 0.736)
>>> params = {"MOT_THST_EXPO": ap.value, "MOT_BAT_VOLT_MAX": 25.2, "MOT_BAT_VOLT_MIN": 21.0,
...           "MOT_SPIN_MIN": 0.15, "MOT_SPIN_MAX": 0.95}
>>> round(hover_throttle(kruk, "ardupilot", params, 23.1), 3)  # MOT_THST_HOVER
0.523
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from rotortune.airframe.vehicle import Vehicle
from rotortune.core.units import G0
from rotortune.firmware import ardupilot, px4

N_DUTY = 41
N_VOLT = 5


@dataclass(frozen=True)
class UnitCurveError:
    """Remaining error of the global curve for one unit (thrust against the unit model).

    ``rms_n``/``max_n`` in N over the duties and voltages fitted; ``*_pct`` of the unit's
    thrust at full output and full battery.
    """

    unit: str
    kind: str
    rms_n: float
    max_n: float
    rms_pct: float
    max_pct: float
    own_value: float  # the curve parameter that would fit this unit alone


@dataclass(frozen=True)
class ThrustCurveFit:
    """The fitted global curve parameter and its per-unit error.

    Attributes
    ----------
    firmware : {"px4", "ardupilot"}
    parameter : str
        ``THR_MDL_FAC`` or ``MOT_THST_EXPO``.
    value : float
        The fitted value (clipped to the parameter's range).
    unclipped : float
        The least-squares value before clipping (outside the range: the units' curves are
        beyond what the firmware's curve can express, e.g. a dead zone at low duty).
    voltages_v : tuple of float
        Battery voltages fitted.
    units : tuple of UnitCurveError
    """

    firmware: str
    parameter: str
    value: float
    unclipped: float
    voltages_v: tuple[float, ...]
    units: tuple[UnitCurveError, ...]

    def to_dict(self) -> dict:
        return {"firmware": self.firmware, "parameter": self.parameter, "value": self.value,
                "unclipped": self.unclipped,
                "voltages_v": list(self.voltages_v),
                "units": [vars(u).copy() for u in self.units]}


def _unit_thrust(unit, duty, voltage) -> np.ndarray:
    """Thrust of `unit` at `duty` (n,) on every motor, or (n, motors) per motor."""
    duty = np.asarray(duty, dtype=float)
    d = duty if unit.kind == "single" or duty.ndim == 2 else np.column_stack([duty, duty])
    return unit.model.thrust(d, voltage)


def _px4_duty(unit, command) -> np.ndarray:
    """(n, motors) duties of PX4 motor commands (n,) on the unit's motors: each output's
    range starts at its motor's idle (PWM_MAIN_MINn)."""
    x = np.asarray(command, dtype=float)
    return np.column_stack([px4.command_to_duty(x, i) for i in unit.idle_duty])


def _samples(vehicle: Vehicle, firmware: str, spin_min: float, spin_max: float):
    """Per unit: (x, y, scale, thrust_n) where the firmware's model says y = (1-c) x + c x²
    and thrust_n = scale * y is what the firmware expects; the unit model gives the truth."""
    bat = vehicle.spec.battery
    volts = np.linspace(bat.voltage_empty_v, bat.voltage_full_v, N_VOLT)
    out = []
    for u in vehicle.units:
        xs, ys, scales, ts = [], [], [], []
        for v in volts:
            if firmware == "px4":  # commands on the outputs' range from idle
                x = np.linspace(0.0, 1.0, N_DUTY)
                d = _px4_duty(u, x)
                full = float(_unit_thrust(u, [1.0], v)[0])
            else:
                d = np.linspace(spin_min, spin_max, N_DUTY)
                full = float(_unit_thrust(u, [spin_max], bat.voltage_full_v)[0])
                x = (v / bat.voltage_full_v) * (d - spin_min) / (spin_max - spin_min)
            t = _unit_thrust(u, d, v)
            xs.append(x)
            ys.append(t / full)
            scales.append(np.full_like(x, full))
            ts.append(t)
        out.append(tuple(np.concatenate(a) for a in (xs, ys, scales, ts)))
    return tuple(volts), out


def _lsq(x, y, w=None) -> float:
    # y - x = c (x² - x): one linear unknown
    a = x * x - x
    w = np.ones_like(x) if w is None else w
    den = float(np.sum(w * a * a))
    return float(np.sum(w * a * (y - x)) / den) if den > 0 else 0.0


def fit_thrust_curve(vehicle: Vehicle, firmware: str, *, spin_min: float = 0.15,
                     spin_max: float = 0.95) -> ThrustCurveFit:
    """Fit the single global thrust-curve parameter to every motor at once.

    PX4: normalised thrust T(d, V) / T(1, V) against the motor command u in [0, 1] at each
    voltage, model ``(1-f) u + f u²``, where each motor's duty d = idle + (1 - idle) u (its
    output's range starts at its idle duty, PWM_MAIN_MINn). ArduPilot: thrust over the
    thrust at ``spin_max`` and full battery against ``y = (V / V_full) (d - spin_min) /
    (spin_max - spin_min)`` for duty d in [spin_min, spin_max], model ``(1-e) y + e y²``
    (its battery compensation with ``MOT_BAT_VOLT_MAX`` = full battery). Coaxial units run
    at equal commands (ArduPilot: equal upper and lower duty). Each unit is weighted by its
    number of motors, so the fit is over all motors. Linear least squares in the one
    parameter, then clipped to its range.
    """
    volts, samples = _samples(vehicle, firmware, spin_min, spin_max)
    weights = np.concatenate([np.full(len(s[0]), u.model.n_motors)
                              for u, s in zip(vehicle.units, samples)])
    x = np.concatenate([s[0] for s in samples])
    y = np.concatenate([s[1] for s in samples])
    lo, hi = (0.0, 1.0) if firmware == "px4" else (-1.0, 1.0)
    unclipped = _lsq(x, y, weights)
    value = float(np.clip(unclipped, lo, hi))
    errors = []
    for u, (xu, yu, scale, t) in zip(vehicle.units, samples):
        pred = scale * ((1 - value) * xu + value * xu * xu)
        err = pred - t
        ref = float(_unit_thrust(u, [1.0], vehicle.spec.battery.voltage_full_v)[0])
        rms, mx = float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err)))
        errors.append(UnitCurveError(u.name, u.kind, rms, mx, 100 * rms / ref, 100 * mx / ref,
                                     float(np.clip(_lsq(xu, yu), lo, hi))))
    name = "THR_MDL_FAC" if firmware == "px4" else "MOT_THST_EXPO"
    return ThrustCurveFit(firmware, name, value, unclipped, volts, tuple(errors))


def _motor_duties_to_thrust(vehicle: Vehicle, duty: np.ndarray, voltage_v: float) -> float:
    """Vertical thrust (N, up) of all units with per-output duties `duty`."""
    total = 0.0
    for u in vehicle.units:
        d = duty[list(u.spec.motors)]
        total += float(u.model.thrust(d.reshape(1, -1) if u.kind == "coaxial" else d,
                                      voltage_v)[0]) * -u.axis[2]
    return total


def hover_throttle(vehicle: Vehicle, firmware: str, params: dict[str, float],
                   voltage_v: float) -> float | None:
    """The collective the firmware needs to hover at `voltage_v`, through its own chain.

    PX4: thrust-z demand h -> actuators ``h * -mix[:, thrust_z]`` -> THR_MDL_FAC command ->
    duty on each output's range from the motor's idle; ArduPilot: throttle h -> compensation
    ``h / lift_max`` -> throttle factors -> thrust curve -> actuator (duty). Solved so that
    the unit models carry the weight; None when even full collective cannot.
    """
    weight = vehicle.mass_kg * G0
    if firmware == "px4":
        col = -px4.allocation(params).mix[:, 5]
        fac = float(params.get("THR_MDL_FAC", 0.0))

        idle = vehicle.idle_duty

        def duties(h):
            return px4.command_to_duty(
                np.clip(px4.thrust_to_command(fac, np.clip(h * col, 0, 1)), 0, 1), idle)
    else:
        f = ardupilot.motor_factors(vehicle)[:, 3]
        args = (float(params["MOT_THST_EXPO"]), voltage_v, float(params["MOT_BAT_VOLT_MAX"]),
                float(params["MOT_BAT_VOLT_MIN"]), float(params["MOT_SPIN_MIN"]),
                float(params["MOT_SPIN_MAX"]))
        lm = float(ardupilot.lift_max(args[0], voltage_v, args[2], args[3]))

        def duties(h):
            return ardupilot.thrust_to_actuator(np.clip(h / lm, 0, 1) * f, *args)

    def excess(h):
        return _motor_duties_to_thrust(vehicle, duties(h), voltage_v) - weight

    if excess(1.0) < 0:
        return None
    return float(brentq(excess, 0.0, 1.0, xtol=1e-6))
