"""Everything a firmware needs from the vehicle besides the PID gains.

`derive` turns a vehicle (geometry, unit models, battery, PWM range, idle duties, gyro
filter) into PX4 or ArduPilot parameters: rotor geometry and CT/KM or the frame and motor
factors, the global thrust curve with its per-unit error, battery compensation, the hover
collective and the motors' idle (PX4 ``PWM_MAIN_MINn``, ``MPC_THR_MIN``; ArduPilot
``MOT_SPIN_MIN``, ``MOT_SPIN_ARM``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rotortune.airframe.vehicle import Vehicle
from rotortune.core.firmware_params import PX4_MAX_ROTORS, checked_firmware, defaults, documented
from rotortune.firmware import ardupilot, px4
from rotortune.firmware.rotors import reference_voltage
from rotortune.firmware.thrust_curve import ThrustCurveFit, fit_thrust_curve, hover_throttle

#: MOT_SPIN_ARM (armed, on the ground) this far below MOT_SPIN_MIN (in flight)
SPIN_ARM_BELOW_MIN = 0.02


def idle_thrust_share(vehicle: Vehicle, voltage_v: float) -> float:
    """The largest share of its full thrust any unit gives with its motors at idle: a
    collective below it is one the idling motors exceed anyway (PX4's MPC_THR_MIN).

    Examples
    --------
    >>> from rotortune import load_vehicle
    >>> round(idle_thrust_share(load_vehicle("kruk"), 23.1), 4)  # the coaxial units' idle
    0.0409
    """
    share = 0.0
    for u in vehicle.units:
        full = float(u.model.thrust(np.ones((1, u.model.n_motors)), voltage_v)[0])
        idle = float(u.model.thrust(np.array([u.idle_duty]), voltage_v)[0])
        share = max(share, idle / full if full > 0 else 0.0)
    return max(share, 0.0)


def _px4_idle(vehicle: Vehicle, given: dict, voltage_v: float, notes: list[str]) -> dict:
    """PWM_MAIN_MINn at each motor's idle, PWM_MAIN_MAXn at full duty, MPC_THR_MIN not below
    the idle thrust (rotor n on output n + 1: PWM_MAIN_FUNCn must say so)."""
    pwm = vehicle.spec.pwm_us
    out: dict[str, float] = {}
    idle = vehicle.idle_duty
    if len(idle) > PX4_MAX_ROTORS:
        return out  # rotor_params refuses the vehicle first
    for m, x in enumerate(idle):  # rounded up: never below the idle duty
        out[f"PWM_MAIN_MIN{m + 1}"] = math.ceil(pwm.min + float(x) * (pwm.max - pwm.min) - 1e-6)
        out[f"PWM_MAIN_MAX{m + 1}"] = round(pwm.max)
    share = idle_thrust_share(vehicle, voltage_v)
    out["MPC_THR_MIN"] = max(float(given["MPC_THR_MIN"]), share)
    notes.append(f"PWM_MAIN_MINn: motor n-1's idle duty ({', '.join(f'{x:g}' for x in idle)}) "
                 f"of the vehicle's pwm_us {pwm.min:g}-{pwm.max:g} us, motor n-1 on MAIN n; "
                 f"MPC_THR_MIN {out['MPC_THR_MIN']:.3g}, not below the idle thrust "
                 f"({share:.3f} of full)")
    return out


def _ardupilot_idle(vehicle: Vehicle, params: dict | None, notes: list[str]) -> dict:
    """MOT_SPIN_MIN at the highest idle duty of the vehicle's motors (ArduPilot has one for
    all of them) and MOT_SPIN_ARM a little below, unless `params` give them."""
    params = params or {}
    out: dict[str, float] = {}
    idle = float(np.max(vehicle.idle_duty))
    if "MOT_SPIN_MIN" not in params:
        out["MOT_SPIN_MIN"] = idle
    spin_min = float(params.get("MOT_SPIN_MIN", idle))
    if "MOT_SPIN_ARM" not in params:
        arm_max = documented("ardupilot", "MOT_SPIN_ARM").max
        arm = max(spin_min - SPIN_ARM_BELOW_MIN, 0.0)
        out["MOT_SPIN_ARM"] = round(min(arm, arm_max) if arm_max is not None else arm, 6)
    arm = float(out.get("MOT_SPIN_ARM", params.get("MOT_SPIN_ARM", 0.0)))
    if spin_min < idle - 1e-9:
        below = [str(m) for m, x in enumerate(vehicle.idle_duty) if x > spin_min + 1e-9]
        notes.append(f"warning: MOT_SPIN_MIN {spin_min:g} is below the idle duty of motor(s) "
                     f"{', '.join(below)} (up to {idle:g}): they can stop in flight")
    else:
        notes.append(f"MOT_SPIN_MIN {spin_min:g}: the highest idle duty of the motors (one "
                     f"value for all of them); MOT_SPIN_ARM {arm:g}")
    return out


@dataclass(frozen=True)
class Derived:
    """Firmware parameters derived from a vehicle.

    Attributes
    ----------
    firmware : {"px4", "ardupilot"}
    params : dict of str -> float
        The derived parameters only (gains are not derived).
    fit : ThrustCurveFit
        The global thrust curve and the remaining error of every unit.
    hover : dict of str -> float or None
        Hover collective at ``empty``, ``reference`` and ``full`` battery (None: cannot hover).
    script : str or None
        ArduPilot scripting-matrix Lua script when no standard frame matches.
    notes : list of str
    """

    firmware: str
    params: dict[str, float]
    fit: ThrustCurveFit
    hover: dict[str, float | None]
    script: str | None = None
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"firmware": self.firmware, "params": dict(self.params),
                "thrust_curve": self.fit.to_dict(), "hover": dict(self.hover),
                "script": self.script, "notes": list(self.notes)}


def derive(vehicle: Vehicle, firmware: str, params: dict[str, float] | None = None) -> Derived:
    """Derive the vehicle parameters of `firmware` for `vehicle`.

    Parameters
    ----------
    vehicle : Vehicle
    firmware : {"px4", "ardupilot"}
    params : dict, optional
        Parameters already chosen (e.g. the gains file's); ``MOT_SPIN_MIN``/``MOT_SPIN_MAX``
        and ``THR_MDL_FAC``-independent settings are read from them; ``MOT_SPIN_MIN`` not
        given is the vehicle's highest idle duty, the others the firmware's defaults.

    Examples
    --------
    >>> from rotortune import load_vehicle
    >>> d = derive(load_vehicle("falcon-v5"), "ardupilot")
    >>> d.params["FRAME_CLASS"], d.params["FRAME_TYPE"]
    (4, 1)
    """
    firmware = checked_firmware(firmware)
    given = {**defaults(firmware), **(params or {})}
    bat = vehicle.spec.battery
    volts = {"empty": bat.voltage_empty_v, "reference": reference_voltage(vehicle),
             "full": bat.voltage_full_v}
    gyro = vehicle.spec.sensors.gyro_cutoff_hz
    notes: list[str] = []
    if firmware == "px4":
        out = px4.rotor_params(vehicle)
        fit = fit_thrust_curve(vehicle, "px4")
        out["THR_MDL_FAC"] = fit.value
        out.update(_px4_idle(vehicle, given, volts["reference"], notes))
        chain = {**given, **out}
        hover = {k: hover_throttle(vehicle, "px4", chain, v) for k, v in volts.items()}
        if hover["reference"] is not None:
            out["MPC_THR_HOVER"] = hover["reference"]
        if gyro is not None:
            out["IMU_GYRO_CUTOFF"] = float(gyro)
        notes.append(f"CA_ROTORn_CT: thrust (N) at full duty at {volts['reference']:.2f} V; "
                     "PX4 motor outputs must span the vehicle's pwm_us "
                     f"({vehicle.spec.pwm_us.min:g}-{vehicle.spec.pwm_us.max:g} us)")
        script = None
    else:
        mix = ardupilot.mixer(vehicle)
        notes += mix.notes
        out = dict(mix.params)
        out.update(_ardupilot_idle(vehicle, params, notes))
        given.update({k: v for k, v in out.items() if k not in (params or {})})
        smin, smax = float(given["MOT_SPIN_MIN"]), float(given["MOT_SPIN_MAX"])
        fit = fit_thrust_curve(vehicle, "ardupilot", spin_min=smin, spin_max=smax)
        out.update({"MOT_THST_EXPO": fit.value, "MOT_BAT_VOLT_MAX": bat.voltage_full_v,
                    "MOT_BAT_VOLT_MIN": bat.voltage_empty_v,
                    "MOT_PWM_MIN": round(vehicle.spec.pwm_us.min),
                    "MOT_PWM_MAX": round(vehicle.spec.pwm_us.max)})
        chain = {**given, **out}
        hover = {k: hover_throttle(vehicle, "ardupilot", chain, v) for k, v in volts.items()}
        if hover["reference"] is not None:
            out["MOT_THST_HOVER"] = hover["reference"]
        if gyro is not None:
            out["INS_GYRO_FILTER"] = float(gyro)
        script = mix.script
    worst = max(fit.units, key=lambda u: u.max_pct)
    notes.append(f"{fit.parameter} {fit.value:.3f} fits all {vehicle.n_motors} motors over "
                 f"{bat.voltage_empty_v:g}-{bat.voltage_full_v:g} V; worst unit {worst.unit}: "
                 f"RMS {worst.rms_n:.3f} N ({worst.rms_pct:.1f} %), max {worst.max_n:.3f} N "
                 f"({worst.max_pct:.1f} %) of its full thrust")
    if any(h is None for h in hover.values()):
        notes.append("the firmware chain cannot hover at "
                     + ", ".join(k for k, h in hover.items() if h is None) + " battery")
    return Derived(firmware, out, fit, hover, script, notes)
