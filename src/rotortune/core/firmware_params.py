"""Every firmware parameter rotortune reads or writes: default, documented range, unit, type.

Ranges are the firmwares' own documentation (PX4 ``*_params.c`` / ``module.yaml``, ArduPilot
``@Range`` comments); `check` refuses (or clamps) a value outside them, so an exported file
never carries a value the ground station would reject or the firmware would silently limit.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from rotortune.core.errors import InputError

Firmware = Literal["px4", "ardupilot"]
FIRMWARES: tuple[Firmware, ...] = ("px4", "ardupilot")
PX4_MAX_ROTORS = 12        # CA_ROTOR0..11 (PX4 v1.14+; v1.13 had 8)
AP_MAX_MOTORS = 12         # MOT_1..12 of AP_MotorsMatrix
AP_SERVO_OUTPUTS = 32      # SERVO1..32_FUNCTION


@dataclass(frozen=True)
class ParamSpec:
    """One firmware parameter as documented.

    Attributes
    ----------
    name : str
        Parameter name; ``{n}`` stands for an instance number (``CA_ROTOR{n}_PX``).
    default : float
        The firmware's default.
    min, max : float or None
        Documented range (None: unbounded on that side).
    unit : str
        Documented unit ("" when none; "norm" for PX4's normalised values).
    description : str
        One line.
    type : {"float", "int"}
        Stored type: QGroundControl writes 9 (REAL32) or 6 (INT32).
    special : tuple of float
        Values with a documented meaning outside the range (e.g. 0 = disabled).
    instances : range
        Values of ``n`` for a pattern name.
    """

    name: str
    default: float
    min: float | None
    max: float | None
    unit: str
    description: str
    type: str = "float"
    special: tuple[float, ...] = ()
    instances: range = range(0)

    def in_range(self, value: float) -> bool:
        """True when `value` is within the documented range or one of the special values."""
        if value in self.special:
            return True
        return (self.min is None or value >= self.min) and (self.max is None or value <= self.max)

    def limit(self, value: float, rel_tol: float = 1e-9) -> str | None:
        """Where `value` sits against the documented range: ``"at min"``, ``"at max"`` (on
        the limit, within `rel_tol` of it), ``"below min"``, ``"above max"``, or None
        (strictly inside, or one of the special values).

        Examples
        --------
        >>> s = ParamSpec("MPC_Z_P", 1.0, 0.0, 1.5, "1/s", "vertical position gain")
        >>> s.limit(1.5), s.limit(1.5 - 1e-12), s.limit(1.2), s.limit(1.6), s.limit(0.0)
        ('at max', 'at max', None, 'above max', 'at min')
        """
        if value in self.special:
            return None
        for bound, side in ((self.min, "min"), (self.max, "max")):
            if bound is not None and abs(value - bound) <= rel_tol * max(1.0, abs(bound)):
                return f"at {side}"
        if self.min is not None and value < self.min:
            return "below min"
        if self.max is not None and value > self.max:
            return "above max"
        return None

    def range_text(self) -> str:
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        extra = "".join(f" or {s:g}" for s in self.special)
        return f"[{lo}, {hi}]{extra}" + (f" {self.unit}" if self.unit else "")


def _rate_axis(axis: str, p, i, d, p_max) -> list[ParamSpec]:
    # PX4 src/modules/mc_rate_control/mc_rate_control_params.c
    return [
        ParamSpec(f"MC_{axis}RATE_P", p, 0.0 if axis == "YAW" else 0.01, p_max, "",
                  f"{axis.lower()} rate proportional gain (normalised torque per rad/s)"),
        ParamSpec(f"MC_{axis}RATE_I", i, 0.0, None, "", f"{axis.lower()} rate integral gain"),
        ParamSpec(f"MC_{axis}RATE_D", d, 0.0, 0.01 if axis == "ROLL" else None, "",
                  f"{axis.lower()} rate derivative gain (on the measured rate)"),
        ParamSpec(f"MC_{axis}RATE_FF", 0.0, 0.0, None, "", f"{axis.lower()} rate feed-forward"),
        ParamSpec(f"MC_{axis}RATE_K", 1.0, 0.01, 5.0, "",
                  f"{axis.lower()} rate controller gain scaling P, I and D"),
    ]


_ROTOR = range(PX4_MAX_ROTORS)

PX4: tuple[ParamSpec, ...] = (
    *_rate_axis("ROLL", 0.15, 0.2, 0.003, 0.5),
    *_rate_axis("PITCH", 0.15, 0.2, 0.003, 0.6),
    *_rate_axis("YAW", 0.2, 0.1, 0.0, 0.6),
    ParamSpec("MC_RR_INT_LIM", 0.30, 0.0, None, "", "roll rate integrator limit"),
    ParamSpec("MC_PR_INT_LIM", 0.30, 0.0, None, "", "pitch rate integrator limit"),
    ParamSpec("MC_YR_INT_LIM", 0.30, 0.0, None, "", "yaw rate integrator limit"),
    # src/modules/mc_att_control/mc_att_control_params.c
    ParamSpec("MC_ROLL_P", 6.5, 0.0, 12.0, "1/s", "roll angle gain: rate demand per rad"),
    ParamSpec("MC_PITCH_P", 6.5, 0.0, 12.0, "1/s", "pitch angle gain: rate demand per rad"),
    ParamSpec("MC_YAW_P", 2.8, 0.0, 5.0, "1/s", "yaw angle gain: rate demand per rad"),
    ParamSpec("MC_YAW_WEIGHT", 0.4, 0.0, 1.0, "",
              "yaw share of the attitude error (roll and pitch first)"),
    ParamSpec("MC_ROLLRATE_MAX", 220.0, 0.0, 1800.0, "deg/s", "roll rate limit"),
    ParamSpec("MC_PITCHRATE_MAX", 220.0, 0.0, 1800.0, "deg/s", "pitch rate limit"),
    ParamSpec("MC_YAWRATE_MAX", 200.0, 0.0, 1800.0, "deg/s", "yaw rate limit"),
    # src/modules/sensors/vehicle_angular_velocity/imu_gyro_parameters.c
    ParamSpec("IMU_GYRO_CUTOFF", 40.0, 0.0, 1000.0, "Hz", "gyro low-pass cutoff (0: off)"),
    ParamSpec("IMU_DGYRO_CUTOFF", 30.0, 0.0, 1000.0, "Hz",
              "angular-acceleration (D-term) low-pass cutoff"),
    ParamSpec("IMU_GYRO_NF0_FRQ", 0.0, 0.0, 1000.0, "Hz", "gyro notch 0 centre (0: off)"),
    ParamSpec("IMU_GYRO_NF0_BW", 20.0, 0.0, 100.0, "Hz", "gyro notch 0 bandwidth"),
    ParamSpec("IMU_GYRO_NF1_FRQ", 0.0, 0.0, 1000.0, "Hz", "gyro notch 1 centre (0: off)"),
    ParamSpec("IMU_GYRO_NF1_BW", 20.0, 0.0, 100.0, "Hz", "gyro notch 1 bandwidth"),
    ParamSpec("IMU_GYRO_DNF_EN", 0, 0, 3, "", "dynamic notches (bitmask: 1 ESC RPM, 2 FFT)",
              "int"),
    ParamSpec("IMU_GYRO_DNF_HMC", 3, 1, 7, "", "ESC RPM notch: harmonics per motor", "int"),
    ParamSpec("IMU_GYRO_DNF_MIN", 25.0, 0.0, 1000.0, "Hz",
              "dynamic notches: lowest centre (below it the notch is off)"),
    ParamSpec("IMU_GYRO_DNF_BW", 15.0, 5.0, 30.0, "Hz", "ESC RPM notch bandwidth"),
    # src/modules/control_allocator/module.yaml
    ParamSpec("CA_ROTOR_COUNT", 0, 0, PX4_MAX_ROTORS, "", "number of rotors", "int"),
    ParamSpec("CA_ROTOR{n}_PX", 0.0, -100.0, 100.0, "m", "rotor position, body x (forward)",
              instances=_ROTOR),
    ParamSpec("CA_ROTOR{n}_PY", 0.0, -100.0, 100.0, "m", "rotor position, body y (right)",
              instances=_ROTOR),
    ParamSpec("CA_ROTOR{n}_PZ", 0.0, -100.0, 100.0, "m", "rotor position, body z (down)",
              instances=_ROTOR),
    ParamSpec("CA_ROTOR{n}_AX", 0.0, -100.0, 100.0, "", "thrust axis, body x (normalised)",
              instances=_ROTOR),
    ParamSpec("CA_ROTOR{n}_AY", 0.0, -100.0, 100.0, "", "thrust axis, body y (normalised)",
              instances=_ROTOR),
    ParamSpec("CA_ROTOR{n}_AZ", -1.0, -100.0, 100.0, "", "thrust axis, body z (normalised)",
              instances=_ROTOR),
    ParamSpec("CA_ROTOR{n}_CT", 6.5, 0.0, 100.0, "", "thrust coefficient: T = CT u²",
              instances=_ROTOR),
    ParamSpec("CA_ROTOR{n}_KM", 0.05, -1.0, 1.0, "m",
              "moment ratio: torque = KM thrust, > 0 for ccw", instances=_ROTOR),
    # src/lib/mixer_module/params.c
    ParamSpec("THR_MDL_FAC", 0.0, 0.0, 1.0, "", "thrust model: t = (1-f) u + f u²"),
    # src/drivers/pwm_out/module.yaml (standard_params min, max): motor output n's range,
    # the motor command 0 at MIN (idle, spin-min), 1 at MAX
    ParamSpec("PWM_MAIN_MIN{n}", 1000, 800, 1400, "us",
              "output's pulse at motor command 0 (idle: the motor keeps turning)", "int",
              instances=range(1, PX4_MAX_ROTORS + 1)),
    ParamSpec("PWM_MAIN_MAX{n}", 2000, 1600, 2200, "us", "output's pulse at motor command 1",
              "int", instances=range(1, PX4_MAX_ROTORS + 1)),
    # src/modules/mc_pos_control/multicopter_position_control_*_params.c
    ParamSpec("MPC_Z_P", 1.0, 0.0, 1.5, "1/s", "vertical position gain"),
    ParamSpec("MPC_Z_VEL_P_ACC", 4.0, 2.0, 15.0, "1/s", "vertical velocity P (m/s² per m/s)"),
    ParamSpec("MPC_Z_VEL_I_ACC", 2.0, 0.2, 3.0, "1/s²", "vertical velocity I (m/s² per m)"),
    ParamSpec("MPC_Z_VEL_D_ACC", 0.0, 0.0, 2.0, "", "vertical velocity D (m/s² per m/s²)"),
    ParamSpec("MPC_THR_HOVER", 0.5, 0.1, 0.8, "norm", "collective thrust to hover"),
    ParamSpec("MPC_THR_MIN", 0.12, 0.05, 0.5, "norm", "minimum collective thrust"),
    ParamSpec("MPC_THR_MAX", 1.0, 0.0, 1.0, "norm", "maximum collective thrust"),
    ParamSpec("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "m/s", "maximum climb rate"),
    ParamSpec("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "m/s", "maximum descent rate"),
)


def _ap_rate(axis: str, p: float, p_rng: tuple[float, float], i: float,
             i_rng: tuple[float, float], d: float, d_max: float, fltt: float, flte: float,
             fltd: float, fltt_rng: tuple[float, float], flte_max: float,
             fltd_rng: tuple[float, float]) -> list[ParamSpec]:
    # ArduPilot libraries/AC_AttitudeControl/AC_AttitudeControl_Multi.cpp (@Range)
    a = {"RLL": "roll", "PIT": "pitch", "YAW": "yaw"}[axis]
    return [
        ParamSpec(f"ATC_RAT_{axis}_P", p, *p_rng, "", f"{a} rate P (motor output per rad/s)"),
        ParamSpec(f"ATC_RAT_{axis}_I", i, *i_rng, "", f"{a} rate I"),
        ParamSpec(f"ATC_RAT_{axis}_D", d, 0.0, d_max, "", f"{a} rate D"),
        ParamSpec(f"ATC_RAT_{axis}_FF", 0.0, 0.0, 0.5, "", f"{a} rate feed-forward"),
        ParamSpec(f"ATC_RAT_{axis}_IMAX", 0.5, 0.0, 1.0, "", f"{a} rate integrator limit"),
        ParamSpec(f"ATC_RAT_{axis}_FLTT", fltt, *fltt_rng, "Hz", f"{a} rate target filter",
                  special=(0.0,)),
        ParamSpec(f"ATC_RAT_{axis}_FLTE", flte, 0.0, flte_max, "Hz", f"{a} rate error filter"),
        ParamSpec(f"ATC_RAT_{axis}_FLTD", fltd, *fltd_rng, "Hz", f"{a} rate derivative filter",
                  special=(0.0,)),
    ]


ARDUPILOT: tuple[ParamSpec, ...] = (
    *_ap_rate("RLL", 0.135, (0.01, 0.5), 0.135, (0.01, 2.0), 0.0036, 0.05, 20.0, 0.0, 20.0,
              (5.0, 100.0), 100.0, (5.0, 100.0)),
    *_ap_rate("PIT", 0.135, (0.01, 0.5), 0.135, (0.01, 2.0), 0.0036, 0.05, 20.0, 0.0, 20.0,
              (5.0, 100.0), 100.0, (5.0, 100.0)),
    *_ap_rate("YAW", 0.18, (0.1, 2.5), 0.018, (0.01, 1.0), 0.0, 0.02, 20.0, 2.5, 0.0,
              (1.0, 50.0), 20.0, (5.0, 50.0)),
    # libraries/AC_AttitudeControl/AC_AttitudeControl.cpp
    ParamSpec("ATC_ANG_RLL_P", 4.5, 3.0, 12.0, "1/s", "roll angle P: rate demand per rad"),
    ParamSpec("ATC_ANG_PIT_P", 4.5, 3.0, 12.0, "1/s", "pitch angle P: rate demand per rad"),
    ParamSpec("ATC_ANG_YAW_P", 4.5, 3.0, 12.0, "1/s", "yaw angle P: rate demand per rad"),
    ParamSpec("ATC_RATE_R_MAX", 0.0, 0.0, 1080.0, "deg/s", "roll rate limit (0: none)"),
    ParamSpec("ATC_RATE_P_MAX", 0.0, 0.0, 1080.0, "deg/s", "pitch rate limit (0: none)"),
    ParamSpec("ATC_RATE_Y_MAX", 0.0, 0.0, 1080.0, "deg/s", "yaw rate limit (0: none)"),
    ParamSpec("ATC_ACCEL_R_MAX", 110000.0, 0.0, 180000.0, "cdeg/s²",
              "roll acceleration limit; half of it shapes the angle loop (0: linear P)"),
    ParamSpec("ATC_ACCEL_P_MAX", 110000.0, 0.0, 180000.0, "cdeg/s²",
              "pitch acceleration limit; half of it shapes the angle loop (0: linear P)"),
    ParamSpec("ATC_ACCEL_Y_MAX", 27000.0, 0.0, 72000.0, "cdeg/s²",
              "yaw acceleration limit; half of it shapes the angle loop (0: linear P)"),
    ParamSpec("ATC_THR_MIX_MAX", 0.5, 0.5, 0.9, "",
              "throttle vs attitude priority in flight (throttle_avg_max mix)"),
    # libraries/AP_InertialSensor/AP_InertialSensor.cpp
    ParamSpec("INS_GYRO_FILTER", 20.0, 0.0, 256.0, "Hz", "gyro low-pass cutoff"),
    # libraries/Filter/HarmonicNotchFilter.cpp (HarmonicNotchFilterParams)
    ParamSpec("INS_HNTCH_ENABLE", 0, 0, 1, "", "harmonic notch on", "int"),
    ParamSpec("INS_HNTCH_FREQ", 80.0, 10.0, 495.0, "Hz",
              "harmonic notch base centre (throttle mode: at the reference throttle)"),
    ParamSpec("INS_HNTCH_BW", 40.0, 5.0, 250.0, "Hz",
              "harmonic notch bandwidth (its ratio to FREQ is kept over the harmonics)"),
    ParamSpec("INS_HNTCH_ATT", 40.0, 5.0, 50.0, "dB", "harmonic notch attenuation"),
    ParamSpec("INS_HNTCH_HMNCS", 3, 0, 65535, "", "harmonics notched (bitmask: 1 the "
              "base frequency, 2 its 2nd harmonic, 4 the 3rd, ...)", "int"),
    ParamSpec("INS_HNTCH_REF", 0.0, 0.0, 1.0, "",
              "throttle mode: the throttle at FREQ (0: no dynamic update)"),
    ParamSpec("INS_HNTCH_MODE", 1, 0, 5, "", "tracking: 0 fixed, 1 throttle, 2 RPM sensor, "
              "3 ESC telemetry, 4 FFT, 5 second RPM sensor", "int"),
    ParamSpec("INS_HNTCH_FM_RAT", 1.0, 0.1, 1.0, "",
              "throttle mode: lowest centre as a share of FREQ"),
    # libraries/AP_Motors/AP_Motors_Thrust_Linearization.cpp, AP_MotorsMulticopter.cpp
    ParamSpec("MOT_THST_EXPO", 0.65, -1.0, 1.0, "", "thrust curve: 0 linear, 1 quadratic"),
    ParamSpec("MOT_SPIN_ARM", 0.10, 0.0, 0.2, "", "output when armed, fraction of range"),
    ParamSpec("MOT_SPIN_MIN", 0.15, 0.0, 0.3, "", "output where thrust starts"),
    ParamSpec("MOT_SPIN_MAX", 0.95, 0.9, 1.0, "", "output where thrust saturates"),
    ParamSpec("MOT_THST_HOVER", 0.35, 0.125, 0.6875, "", "throttle (thrust) to hover"),
    ParamSpec("MOT_BAT_VOLT_MAX", 0.0, 6.0, 53.0, "V", "battery compensation: full voltage "
              "(0: off)", special=(0.0,)),
    ParamSpec("MOT_BAT_VOLT_MIN", 0.0, 6.0, 42.0, "V", "battery compensation: empty voltage "
              "(0: off)", special=(0.0,)),
    ParamSpec("MOT_YAW_HEADROOM", 200, 0, 500, "PWM",
              "yaw headroom kept when roll/pitch saturate (1/1000 of the range)", "int"),
    ParamSpec("MOT_PWM_MIN", 0, 0, 2000, "us", "ESC pulse of output 0 (0: from RC3)", "int"),
    ParamSpec("MOT_PWM_MAX", 0, 0, 2000, "us", "ESC pulse of output 1 (0: from RC3)", "int"),
    # libraries/AC_AttitudeControl/AC_PosControl.cpp
    ParamSpec("PSC_POSZ_P", 1.0, 1.0, 3.0, "1/s", "altitude P: climb rate per m"),
    ParamSpec("PSC_VELZ_P", 5.0, 1.0, 8.0, "1/s", "climb rate P: acceleration per m/s"),
    ParamSpec("PSC_ACCZ_P", 0.5, 0.2, 1.5, "",
              "vertical acceleration P (1/1000 throttle per cm/s²)"),
    ParamSpec("PSC_ACCZ_I", 1.0, 0.0, 3.0, "", "vertical acceleration I"),
    ParamSpec("PSC_ACCZ_D", 0.0, 0.0, 0.4, "", "vertical acceleration D"),
    ParamSpec("PSC_ACCZ_IMAX", 800.0, 0.0, 1000.0, "d%", "vertical acceleration I limit"),
    ParamSpec("PSC_ACCZ_FLTT", 0.0, 1.0, 100.0, "Hz", "vertical acceleration target filter",
              special=(0.0,)),
    ParamSpec("PSC_ACCZ_FLTE", 20.0, 1.0, 100.0, "Hz", "vertical acceleration error filter",
              special=(0.0,)),
    ParamSpec("PSC_ACCZ_FLTD", 0.0, 1.0, 100.0, "Hz", "vertical acceleration D filter",
              special=(0.0,)),
    # ArduCopter/Parameters.cpp: climb and descent rate limits of the altitude modes
    ParamSpec("PILOT_SPEED_UP", 250.0, 50.0, 500.0, "cm/s", "maximum climb rate"),
    ParamSpec("PILOT_SPEED_DN", 0.0, 0.0, 500.0, "cm/s", "maximum descent rate (0: as up)"),
    # ArduCopter/Parameters.cpp, libraries/AP_Motors/AP_Motors_Class.h
    ParamSpec("FRAME_CLASS", 1, 0, 17, "", "frame class (1 quad, 2 hexa, 4 octaquad, 15 "
              "scripting matrix)", "int"),
    ParamSpec("FRAME_TYPE", 1, 0, 19, "", "frame type (0 plus, 1 X)", "int"),
    # libraries/SRV_Channel/SRV_Channel.cpp: Motor1..8 = 33..40, Motor9..12 = 82..85
    ParamSpec("SERVO{n}_FUNCTION", 0, -1, 188, "", "output function (33: Motor1)", "int",
              instances=range(1, AP_SERVO_OUTPUTS + 1)),
)

TABLES = {"px4": PX4, "ardupilot": ARDUPILOT}


def _index(firmware: str) -> tuple[dict[str, ParamSpec], list[tuple[re.Pattern, ParamSpec]]]:
    plain, patterns = {}, []
    for s in TABLES[firmware]:
        if "{n}" in s.name:
            patterns.append((re.compile("^" + s.name.replace("{n}", r"(\d+)") + "$"), s))
        else:
            plain[s.name] = s
    return plain, patterns


def checked_firmware(firmware: str) -> str:
    """`firmware` if it is px4 or ardupilot, else an InputError naming the two."""
    if firmware not in FIRMWARES:
        raise InputError(f"unknown firmware '{firmware}' (expected px4 or ardupilot)")
    return firmware


def spec(firmware: str, name: str) -> ParamSpec | None:
    """The documented parameter `name` of `firmware` (instances resolved), or None."""
    plain, patterns = _index(checked_firmware(firmware))
    if name in plain:
        return plain[name]
    for rx, s in patterns:
        m = rx.match(name)
        if m and int(m.group(1)) in s.instances:
            return s
    return None


def tabled_names(firmware: str) -> list[str]:
    """Every tabled parameter name of `firmware`, pattern names expanded per instance."""
    out = []
    for s in TABLES[checked_firmware(firmware)]:
        out += ([s.name.replace("{n}", str(n)) for n in s.instances] if "{n}" in s.name
                else [s.name])
    return out


def unknown_names(firmware: str, given) -> dict[str, list[str]]:
    """The names in `given` that are not tabled parameters of `firmware`, each with the
    closest tabled names (difflib, best first; [] when none is close).

    Examples
    --------
    >>> unknown_names("px4", ["MC_ROLLRATE_P", "MC_ROLRATE_I"])  # doctest: +ELLIPSIS
    {'MC_ROLRATE_I': ['MC_ROLLRATE_I', ...]}
    """
    import difflib

    known = tabled_names(firmware)
    return {n: difflib.get_close_matches(str(n), known, n=3, cutoff=0.6)
            for n in given if spec(firmware, str(n)) is None}


def check_names(firmware: str, given, *, file: str | Path | None = None,
                line=None, field_prefix: str = "", parameter: str | None = None) -> None:
    """Refuse a parameter name a user wrote as gains that `firmware` has not got (a misspelt
    gain is otherwise ignored and the firmware default flies): InputError naming the closest
    valid name, with `file`, the line (``line(name)``, given a function), the field
    ``field_prefix + name`` and the `parameter` the names came in.

    Only for names a user wrote (gains files, ``--set``): a whole parameter file or log
    carries hundreds of parameters rotortune does not table, and those are not errors.

    Examples
    --------
    >>> try:  # doctest: +ELLIPSIS, +NORMALIZE_WHITESPACE
    ...     check_names("px4", ["MC_ROLRATE_I"], parameter="overrides")
    ... except InputError as exc:
    ...     print(exc)
    parameter 'overrides', field 'MC_ROLRATE_I': MC_ROLRATE_I is not a px4 parameter
    rotortune knows: did you mean MC_ROLLRATE_I? (or ...)
    """
    for name, close in unknown_names(firmware, given).items():
        hint = (f"did you mean {close[0]}?" + (f" (or {', '.join(close[1:])})"
                                               if len(close) > 1 else "")
                if close else "see docs/file-formats.md for the parameters rotortune tunes")
        raise InputError(f"{name} is not a {firmware} parameter rotortune knows: {hint}",
                         file=file, line=None if line is None else line(name),
                         field=f"{field_prefix}{name}", parameter=parameter)


def documented(firmware: str, name: str) -> ParamSpec:
    """`spec` of a parameter rotortune knows is tabled; KeyError if it is not (a bug)."""
    s = spec(firmware, name)
    if s is None:
        raise KeyError(f"{name} is not a tabled {firmware} parameter")
    return s


def defaults(firmware: str) -> dict[str, float]:
    """The firmware defaults of every tabled parameter (pattern names left out).

    Examples
    --------
    >>> defaults("px4")["MC_ROLLRATE_P"]
    0.15
    """
    plain, _ = _index(checked_firmware(firmware))
    return {n: (int(s.default) if s.type == "int" else float(s.default)) for n, s in plain.items()}


def check(firmware: str, params: dict[str, float], *, clamp: bool = False,
          source: str | Path | None = None,
          parameter: str | None = None) -> tuple[dict[str, float], list[str]]:
    """Check parameter values against the firmware's documented ranges and types.

    Parameters
    ----------
    firmware : {"px4", "ardupilot"}
    params : dict of str -> float
    clamp : bool
        Clamp out-of-range values to the range (with a warning) instead of refusing them.
    source : path, optional
        File the values came from, named in errors.
    parameter : str, optional
        The Python parameter the values came in (no file), named in errors.

    Returns
    -------
    params : dict
        The values, int-typed parameters as int, clamped where asked.
    warnings : list of str
        Unknown names (kept as they are) and clamped values.

    Raises
    ------
    InputError
        A value outside the documented range (without `clamp`), a non-finite value, or a
        non-integer value for an integer parameter; the message names the parameter, the
        value and the range.
    """
    firmware = checked_firmware(firmware)
    out, warnings = {}, []
    for name, value in params.items():
        value = float(value)
        s = spec(firmware, name)
        if not math.isfinite(value):
            raise InputError(f"{name} = {value}: not a finite number", file=source, field=name,
                             parameter=parameter)
        if s is None:
            warnings.append(f"{name} is not in rotortune's {firmware} table: written unchecked")
            out[name] = value
            continue
        if s.type == "int" and value != round(value):
            raise InputError(f"{name} = {value:g} must be an integer", file=source,
                             field=name, parameter=parameter)
        if not s.in_range(value):
            if not clamp:
                raise InputError(f"{name} = {value:g} is outside the documented range "
                                 f"{s.range_text()} ({s.description}); fix it or export "
                                 "with --clamp", file=source, field=name,
                                 parameter=parameter)
            lo = -math.inf if s.min is None else s.min
            hi = math.inf if s.max is None else s.max
            new = min(max(value, lo), hi)
            warnings.append(f"{name} = {value:g} clamped to {new:g} (range {s.range_text()})")
            value = new
        out[name] = round(value) if s.type == "int" else value
    return out, warnings


@dataclass(frozen=True)
class LimitHit:
    """A parameter on or beyond one of its documented limits.

    Attributes
    ----------
    name : str ; value : float
    where : {"at min", "at max", "below min", "above max"}
    bound : float
        The documented limit it sits on or beyond.
    """

    name: str
    value: float
    where: str
    bound: float

    @property
    def outside(self) -> bool:
        """True when beyond the limit (outside the range), False when on it."""
        return not self.where.startswith("at ")

    def text(self) -> str:
        """``"MC_YAWRATE_P 0.6 (at max 0.6)"``."""
        return f"{self.name} {self.value:g} ({self.where} {self.bound:g})"


def limit_hits(firmware: str, params: dict[str, float],
               rel_tol: float = 1e-9) -> list[LimitHit]:
    """The parameters of `params` that sit on a documented limit of `firmware` or beyond
    one, in the order given; names rotortune does not table are left out.

    The one place that says whether a gain is at or over its limit: the report's verdict
    flags these by name and value, and `check` refuses those outside.

    Examples
    --------
    >>> hits = limit_hits("px4", {"MC_YAWRATE_P": 0.6, "MC_ROLLRATE_P": 0.2,
    ...                           "MPC_Z_P": 1.5, "MC_PITCH_P": 12.5, "NOT_TABLED": 1.0})
    >>> [h.text() for h in hits]
    ['MC_YAWRATE_P 0.6 (at max 0.6)', 'MPC_Z_P 1.5 (at max 1.5)',
     'MC_PITCH_P 12.5 (above max 12)']
    >>> [h.outside for h in hits]
    [False, False, True]
    >>> limit_hits("ardupilot", {"ATC_RAT_RLL_FLTT": 0.0})  # 0: a special value (off)
    []
    """
    out = []
    for name, value in params.items():
        s = spec(firmware, name)
        if s is None:
            continue
        value = float(value)
        where = s.limit(value, rel_tol)
        if where is not None:
            bound = s.min if where.endswith("min") else s.max
            assert bound is not None  # a side without a bound is never hit
            out.append(LimitHit(name, value, where, bound))
    return out


def param_type(firmware: str, name: str) -> str:
    """``"int"`` or ``"float"``: the table's type; names not in the table are floats."""
    s = spec(firmware, name)
    return s.type if s is not None else "float"
