"""Everything a firmware needs from the vehicle besides the PID gains.

`derive` turns a vehicle (geometry, unit models, battery, PWM range, gyro filter) into PX4
or ArduPilot parameters: rotor geometry and CT/KM or the frame and motor factors, the global
thrust curve with its per-unit error, battery compensation and the hover collective.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from rotortune.airframe.vehicle import Vehicle
from rotortune.firmware import ardupilot, px4
from rotortune.firmware.params import checked_firmware, defaults
from rotortune.firmware.rotors import reference_voltage
from rotortune.firmware.thrust_curve import ThrustCurveFit, fit_thrust_curve, hover_throttle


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
        and ``THR_MDL_FAC``-independent settings are read from them, defaults otherwise.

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
