"""The PX4 and ArduPilot controller structures as the kernel's gains vector, both ways.

A firmware structure's gains are its own parameters by name (``MC_ROLLRATE_P``,
``ATC_RAT_RLL_P``, ...). `firmware_gains` turns them, completed with the firmware's defaults,
into the loops' gains and the structure block of the kernel's gains vector, in the units the
kernel computes in (rad, rad/s, m, m/s, normalised outputs); `firmware_params` turns a
(tuned) vector back into parameters. Which parameter means what is the firmware's source:
PX4 ``MulticopterRateControl``, ``AttitudeControl``, ``PositionControl``; ArduPilot
``AC_AttitudeControl``, ``AC_PID``, ``AC_PosControl``, ``AP_MotorsMulticopter``.

Examples
--------
>>> g = firmware_gains("px4", {"MC_ROLLRATE_P": 0.2, "MC_ROLLRATE_K": 1.5})
>>> g.shape, round(float(g[G_P]), 3), float(g[G_OUTER])  # roll: K * P; MC_ROLL_P default
((79,), 0.3, 6.5)
>>> round(firmware_params("px4", g, {"MC_ROLLRATE_K": 1.5})["MC_ROLLRATE_P"], 3)
0.2
>>> tuple(round(x, 3) for x in param_range("px4", "roll", "p", {"MC_ROLLRATE_K": 1.5}))
(0.015, 0.75)
>>> ap = firmware_gains("ardupilot", {"PSC_ACCZ_P": 0.5})  # AC_PosControl works in cm
>>> round(float(ap[LOOPS.index("vertical") * N_GAIN + G_P]), 3)
0.05
"""
from __future__ import annotations

import numpy as np

from rotortune.control import ardupilot, px4
from rotortune.control.layout import (
    F0,
    F_ACC_LIM,
    F_BAT_MAX,
    F_BAT_MIN,
    F_CURVE,
    F_DNF,
    F_FLTE,
    F_FLTT,
    F_GYRO_HZ,
    F_HNOTCH,
    F_HOVER,
    F_NOTCH,
    F_RATE_MAX,
    F_SPIN_MAX,
    F_SPIN_MIN,
    F_STRUCTURE,
    F_THR_MAX,
    F_THR_MIN,
    F_THR_MIX,
    F_VZ_DOWN,
    F_VZ_UP,
    F_YAW_HEADROOM,
    F_YAW_WEIGHT,
    G_CUTOFF,
    G_D,
    G_FF,
    G_I,
    G_ILIM,
    G_MID,
    G_OLIM,
    G_OUTER,
    G_P,
    LOOPS,
    N_GAIN,
    N_GAINS,
    NO_LIMIT,
    STRUCTURE_IDS,
)
from rotortune.core.firmware_params import defaults, documented
from rotortune.core.units import G0
from rotortune.firmware.derive import derive
from rotortune.propulsion.compiled import unit_forces_at

#: PX4 parameter names per loop (rate loops: P, I, D scaled by K as MulticopterRateControl does)
PX4_LOOPS = {
    axis: {"outer": f"MC_{axis.upper()}_P", "k": f"MC_{axis.upper()}RATE_K",
           "p": f"MC_{axis.upper()}RATE_P", "i": f"MC_{axis.upper()}RATE_I",
           "d": f"MC_{axis.upper()}RATE_D", "ff": f"MC_{axis.upper()}RATE_FF",
           "i_limit": f"MC_{axis[0].upper()}R_INT_LIM", "rate_max": f"MC_{axis.upper()}RATE_MAX"}
    for axis in ("roll", "pitch", "yaw")}
PX4_LOOPS["vertical"] = {"outer": "MPC_Z_P", "p": "MPC_Z_VEL_P_ACC", "i": "MPC_Z_VEL_I_ACC",
                         "d": "MPC_Z_VEL_D_ACC"}
PX4_VELOCITY_D_CUTOFF_HZ = 5.0  # PX4 differentiates the estimator's velocity, low-passed

_AP_AXIS = {"roll": ("RLL", "R"), "pitch": ("PIT", "P"), "yaw": ("YAW", "Y")}
#: ArduPilot parameter names per loop (AC_PID: P, I, D, FF, IMAX, FLTT, FLTE, FLTD)
AP_LOOPS = {
    axis: {"outer": f"ATC_ANG_{a}_P", "p": f"ATC_RAT_{a}_P", "i": f"ATC_RAT_{a}_I",
           "d": f"ATC_RAT_{a}_D", "ff": f"ATC_RAT_{a}_FF", "i_limit": f"ATC_RAT_{a}_IMAX",
           "fltt": f"ATC_RAT_{a}_FLTT", "flte": f"ATC_RAT_{a}_FLTE", "fltd": f"ATC_RAT_{a}_FLTD",
           "rate_max": f"ATC_RATE_{b}_MAX", "accel_max": f"ATC_ACCEL_{b}_MAX"}
    for axis, (a, b) in _AP_AXIS.items()}
AP_LOOPS["vertical"] = {"outer": "PSC_POSZ_P", "mid": "PSC_VELZ_P", "p": "PSC_ACCZ_P",
                        "i": "PSC_ACCZ_I", "d": "PSC_ACCZ_D", "i_limit": "PSC_ACCZ_IMAX",
                        "fltt": "PSC_ACCZ_FLTT", "flte": "PSC_ACCZ_FLTE", "fltd": "PSC_ACCZ_FLTD"}
# AC_PosControl computes in cm: thr = PID(accel error [cm/s²]) * 0.001, IMAX in 1/1000 throttle
AP_ACCZ_SCALE = 0.1
AP_IMAX_SCALE = 0.001
# AC_AttitudeControl: the sqrt controller's limit is half the accel limit, within these (rad/s²)
_AP_ACCEL_BOUNDS = {"roll": (40.0, 720.0), "pitch": (40.0, 720.0), "yaw": (10.0, 120.0)}


def _merged(structure: str, params: dict | None, vehicle=None) -> dict[str, float]:
    p = defaults(structure)
    if vehicle is not None:
        p.update(derive(vehicle, structure, params).params)
    p.update(params or {})
    return p


def firmware_gains(structure: str, params: dict | None, vehicle=None) -> np.ndarray:
    """The kernel gains vector (`N_GAINS`,) of a PX4 or ArduPilot parameter set.

    Parameters not given take, in order, what `rotortune.firmware.derive` sets up for
    `vehicle` (thrust curve, hover collective, battery compensation, ...) and the
    firmware's defaults.
    """
    p = _merged(structure, params, vehicle)
    g = np.zeros(N_GAINS)
    g[G_ILIM:F0:N_GAIN] = NO_LIMIT
    g[G_OLIM:F0:N_GAIN] = NO_LIMIT
    fw = g[F0:]
    fw[F_STRUCTURE] = STRUCTURE_IDS[structure]
    if structure == "px4":
        for k, loop in enumerate(LOOPS):
            names, b = PX4_LOOPS[loop], k * N_GAIN
            scale = p[names["k"]] if "k" in names else 1.0
            g[b + G_OUTER] = p[names["outer"]]
            g[b + G_P], g[b + G_I], g[b + G_D] = (scale * p[names[x]] for x in "pid")
            if loop == "vertical":
                g[b + G_CUTOFF] = PX4_VELOCITY_D_CUTOFF_HZ
                g[b + G_ILIM] = G0
            else:
                g[b + G_FF] = p[names["ff"]]
                g[b + G_CUTOFF] = p["IMU_DGYRO_CUTOFF"]
                g[b + G_ILIM] = p[names["i_limit"]]
                fw[F_RATE_MAX + k] = np.deg2rad(p[names["rate_max"]])
        fw[F_CURVE] = p["THR_MDL_FAC"]
        fw[F_HOVER] = p["MPC_THR_HOVER"]
        fw[F_THR_MIN], fw[F_THR_MAX] = p["MPC_THR_MIN"], p["MPC_THR_MAX"]
        fw[F_GYRO_HZ] = p["IMU_GYRO_CUTOFF"]
        for j in range(2):  # the static notches (a centre of 0: off)
            fw[F_NOTCH + 2 * j] = p[f"IMU_GYRO_NF{j}_FRQ"]
            fw[F_NOTCH + 2 * j + 1] = p[f"IMU_GYRO_NF{j}_BW"]
        fw[F_VZ_UP], fw[F_VZ_DOWN] = p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"]
        fw[F_YAW_WEIGHT] = p["MC_YAW_WEIGHT"]
        if int(p["IMU_GYRO_DNF_EN"]) & 1:  # the ESC-RPM notches (the FFT ones: not modelled)
            fw[F_DNF:F_DNF + 3] = (int(p["IMU_GYRO_DNF_HMC"]), p["IMU_GYRO_DNF_MIN"],
                                   p["IMU_GYRO_DNF_BW"])
        return g
    for k, loop in enumerate(LOOPS):
        names, b = AP_LOOPS[loop], k * N_GAIN
        unit = AP_ACCZ_SCALE if loop == "vertical" else 1.0
        g[b + G_OUTER] = p[names["outer"]]
        g[b + G_P], g[b + G_I], g[b + G_D] = (unit * p[names[x]] for x in "pid")
        g[b + G_CUTOFF] = p[names["fltd"]]
        fw[F_FLTT + k], fw[F_FLTE + k] = p[names["fltt"]], p[names["flte"]]
        if loop == "vertical":
            g[b + G_MID] = p[names["mid"]]
            # AC_PosControl keeps IMAX large enough to hold the hover throttle
            g[b + G_ILIM] = max(AP_IMAX_SCALE * p[names["i_limit"]], p["MOT_THST_HOVER"])
        else:
            g[b + G_FF] = p[names["ff"]]
            g[b + G_ILIM] = p[names["i_limit"]]
            fw[F_RATE_MAX + k] = np.deg2rad(p[names["rate_max"]])
            lo, hi = _AP_ACCEL_BOUNDS[loop]
            accel = p[names["accel_max"]]  # centidegrees/s², 0 = no limit
            fw[F_ACC_LIM + k] = (0.0 if accel <= 0 else
                                 np.deg2rad(min(max(accel / 100.0 / 2.0, lo), hi)))
    fw[F_CURVE] = p["MOT_THST_EXPO"]
    fw[F_HOVER] = p["MOT_THST_HOVER"]
    fw[F_SPIN_MIN], fw[F_SPIN_MAX] = p["MOT_SPIN_MIN"], p["MOT_SPIN_MAX"]
    fw[F_BAT_MAX], fw[F_BAT_MIN] = p["MOT_BAT_VOLT_MAX"], p["MOT_BAT_VOLT_MIN"]
    fw[F_YAW_HEADROOM] = AP_IMAX_SCALE * p["MOT_YAW_HEADROOM"]
    fw[F_THR_MIX] = p["ATC_THR_MIX_MAX"]
    fw[F_GYRO_HZ] = p["INS_GYRO_FILTER"]
    if p["INS_HNTCH_ENABLE"] > 0 and int(p["INS_HNTCH_HMNCS"]) & 0xF:
        fw[F_HNOTCH:F_HNOTCH + 7] = (
            p["INS_HNTCH_FREQ"], p["INS_HNTCH_BW"], p["INS_HNTCH_ATT"], p["INS_HNTCH_REF"],
            int(p["INS_HNTCH_HMNCS"]) & 0xF, 1.0 if int(p["INS_HNTCH_MODE"]) == 1 else 0.0,
            p["INS_HNTCH_FM_RAT"])
    fw[F_VZ_UP] = p["PILOT_SPEED_UP"] / 100.0
    fw[F_VZ_DOWN] = (p["PILOT_SPEED_DN"] or p["PILOT_SPEED_UP"]) / 100.0
    return g


def firmware_params(structure: str, g: np.ndarray, template: dict | None = None) -> dict:
    """The tuned parameters of a gains vector: `template` (the parameters tuning started
    from) with the loops' P, I, D, FF and angle P replaced from `g`."""
    p = dict(template or {})
    merged = _merged(structure, template)
    table = PX4_LOOPS if structure == "px4" else AP_LOOPS
    for k, loop in enumerate(LOOPS):
        names, b = table[loop], k * N_GAIN
        scale = merged[names["k"]] if "k" in names else 1.0
        if structure == "ardupilot" and loop == "vertical":
            scale = AP_ACCZ_SCALE
            p[names["mid"]] = float(g[b + G_MID])
        p[names["outer"]] = float(g[b + G_OUTER])
        for x, gi in (("p", G_P), ("i", G_I), ("d", G_D)):
            p[names[x]] = float(g[b + gi] / scale)
        if "ff" in names:
            p[names["ff"]] = float(g[b + G_FF])
    return p



def _duties(cv, g: np.ndarray, demand: np.ndarray, voltage_v: float) -> np.ndarray:
    """Motor duties a firmware structure's output path gives for the loops' outputs."""
    fw = g[F0:]
    out = np.zeros(cv.n_motors)
    flags = np.zeros(4)
    if fw[F_STRUCTURE] == STRUCTURE_IDS["px4"]:
        hover = fw[F_HOVER]
        control = np.array([demand[0], demand[1], demand[2],
                            max(min(demand[3] * hover / G0 - hover, -fw[F_THR_MIN]),
                                -fw[F_THR_MAX])])
        px4.allocate(cv.px4_mix, cv.px4_alloc, control, out, flags)
        return np.array([px4.output_duty(px4.command_for_thrust(u, fw[F_CURVE]), idle)
                         for u, idle in zip(out, cv.idle_duty)])
    batt = 1.0
    if fw[F_BAT_MAX] > 0:
        batt = min(max(voltage_v / fw[F_BAT_MAX], fw[F_BAT_MIN] / fw[F_BAT_MAX]), 1.0)
    throttle = fw[F_HOVER] + demand[3]
    avg = max(throttle, throttle * (1 - fw[F_THR_MIX]) + fw[F_HOVER] * fw[F_THR_MIX])
    ardupilot.mix(cv.ap_factors, demand[0], demand[1], demand[2], throttle, avg,
                  1.0 / ardupilot.lift_max(fw[F_CURVE], batt), fw[F_YAW_HEADROOM], out, flags)
    return np.array([ardupilot.actuator_for_thrust(t, fw[F_CURVE], batt, fw[F_SPIN_MIN],
                                                   fw[F_SPIN_MAX]) for t in out])


def duty_floors(g: np.ndarray, idle_duty) -> tuple[np.ndarray, list[str]]:
    """The least duty the output path of `g`'s structure gives each motor (where its mixer
    holds a motor the loops ask less of), and the setting each floor comes from.

    The kernel's own laws at zero demand: the cascade's mixer keeps every motor at or above
    its idle duty (`control.mixer.mix`: ``idle_duty``); PX4's output n starts at
    ``PWM_MAIN_MINn``, which the vehicle's derivation puts at motor n-1's idle
    (`control.px4.output_duty` of command 0: the idle duty itself, not the exported value
    rounded up to the next microsecond); ArduPilot has one ``MOT_SPIN_MIN`` for every motor
    (`control.ardupilot.actuator_for_thrust` at zero thrust: the thrust curve maps it to a
    ratio of 0 of the spin range whatever ``MOT_THST_EXPO`` and the battery, so the duty is
    ``MOT_SPIN_MIN`` itself, above the idle of every motor that idles lower).

    Parameters
    ----------
    g : (`N_GAINS`,) gains vector; its firmware block names the structure
    idle_duty : (motors,) the vehicle's idle duty of every motor (`Vehicle.idle_duty`)

    Returns
    -------
    floors : (motors,) float, duties in [0, 1]
    sources : list of str, per motor: ``"idle_duty"``, ``"PWM_MAIN_MIN3"``,
        ``"MOT_SPIN_MIN 0.28"``

    Examples
    --------
    >>> idle = [0.155, 0.28, 0.13]
    >>> duty_floors(firmware_gains("px4", None), idle)[1]
    ['PWM_MAIN_MIN1', 'PWM_MAIN_MIN2', 'PWM_MAIN_MIN3']
    >>> f, s = duty_floors(firmware_gains("ardupilot", {"MOT_SPIN_MIN": 0.28}), idle)
    >>> f.tolist(), s[2]
    ([0.28, 0.28, 0.28], 'MOT_SPIN_MIN 0.28')
    """
    idle = np.asarray(idle_duty, dtype=float)
    fw = g[F0:]
    if fw[F_STRUCTURE] == STRUCTURE_IDS["px4"]:
        floors = np.array([px4.output_duty(0.0, x) for x in idle])
        sources = [f"PWM_MAIN_MIN{m + 1}" for m in range(len(idle))]
    elif fw[F_STRUCTURE] == STRUCTURE_IDS["ardupilot"]:
        spin = ardupilot.actuator_for_thrust(0.0, fw[F_CURVE], 1.0, fw[F_SPIN_MIN],
                                             fw[F_SPIN_MAX])
        floors = np.full(len(idle), spin)
        sources = [f"MOT_SPIN_MIN {fw[F_SPIN_MIN]:g}"] * len(idle)
    else:
        floors, sources = idle.copy(), ["idle_duty"] * len(idle)
    return np.clip(floors, 0.0, 1.0), sources  # the kernel holds every duty to [0, 1]


def _wrench(cv, duty: np.ndarray, voltage_v: float) -> np.ndarray:
    """(roll, pitch, yaw moment [N·m], thrust along -z [N]) of the units at these duties."""
    w = np.zeros(4)
    for j in range(cv.n_units):
        du = duty[cv.unit_motors[j, 0]]
        dl = duty[cv.unit_motors[j, 1]] if cv.unit_coaxial[j] else 0.0
        t, q, _ = unit_forces_at(cv.unit_params, cv.unit_offset[j], du, dl, voltage_v)
        axis, arm = cv.unit_axis[j], cv.unit_arm[j]
        w[:3] += t * np.cross(arm, axis) + cv.unit_spin[j] * q * axis
        w[3] -= t * axis[2]
    return w


def output_coupling(cv, g: np.ndarray, voltage_v: float, step: float = 0.02) -> np.ndarray:
    """What one unit of each loop's output does at hover through a firmware structure's
    output path and the unit models, (4, 4): column a is the (roll, pitch, yaw moment [N·m],
    thrust [N]) per unit of output a (central differences). Off the diagonal: the
    cross-coupling the firmware's mix leaves on the real vehicle."""
    m = np.zeros((4, 4))
    for a in range(4):
        d = np.zeros(4)
        d[a] = step
        hi = _wrench(cv, _duties(cv, g, d, voltage_v), voltage_v)
        lo = _wrench(cv, _duties(cv, g, -d, voltage_v), voltage_v)
        m[:, a] = (hi - lo) / (2 * step)
    return m


def output_scale(cv, g: np.ndarray, voltage_v: float, step: float = 0.02) -> np.ndarray:
    """What one unit of each loop's output does at hover, (4,): N·m per unit of the roll,
    pitch and yaw outputs, N of thrust per unit of the vertical loop's output (the magnitude
    of `output_coupling`'s diagonal); ones for the cascade, whose outputs are N·m and N
    already."""
    if g[F0 + F_STRUCTURE] == STRUCTURE_IDS["cascade"]:
        return np.ones(4)
    return np.abs(np.diag(output_coupling(cv, g, voltage_v, step)))


def param_range(structure: str, loop: str, key: str, template: dict | None = None
                ) -> tuple[float, float] | None:
    """The documented range of the parameter behind one gain (``outer``, ``mid``, ``p``,
    ``i``, ``d``) of a firmware loop, in the kernel's units (PX4's K applied); None when
    the structure has no such parameter."""
    names = (PX4_LOOPS if structure == "px4" else AP_LOOPS)[loop]
    if key not in names:
        return None
    s = documented(structure, names[key])
    unit = 1.0
    if key in "pid":
        if "k" in names:
            unit = _merged(structure, template)[names["k"]]
        elif structure == "ardupilot" and loop == "vertical":
            unit = AP_ACCZ_SCALE
    lo = 0.0 if s.min is None else s.min
    hi = np.inf if s.max is None else s.max
    return lo * unit, hi * unit
