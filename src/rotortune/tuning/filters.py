"""Gyro filters set before the first flight, from the rotors' frequencies, with their cost.

Every rotor's turning frequency at its hover duty, at full and empty battery, comes from the
bench's rpm fit (`rotortune.airframe.effectiveness.rotor_frequencies`) at the duties the
firmware's own mixer gives at hover (the kernel's hover, `tuning.margins.hover_point`: PX4's
allocation spreads Kruk's rotors over 95-108 Hz where the static optimum puts them at
99-107); the lowest turning frequency in flight from the idle duty. The proposal, per
firmware (the filters the kernel runs, `rotortune.dynamics.kernel`, where it models them):

PX4
  ``IMU_GYRO_NF0_FRQ`` / ``_BW``: the middle of the rotors' fundamentals at hover (all units,
  both battery levels), their spread plus 10 Hz (10 to 100). ``IMU_GYRO_NF1_*``: the same
  for the blade-pass frequencies where they lie below the loop's Nyquist frequency (the
  kernel filters at the loop rate; above it the notch is left off and said so).
  ``IMU_GYRO_CUTOFF``: what flies now (the gains', else the vehicle file's
  ``sensors.gyro_cutoff_hz``, else PX4's 40 Hz), lowered to 0.4 of the lowest fundamental at
  hover where that is below (a second-order Butterworth takes 16 dB off 2.5 times above its
  cutoff), not below 10 Hz. ``IMU_DGYRO_CUTOFF``: likewise from 30 Hz, to 0.3 of it.
  ``IMU_GYRO_DNF_*`` (the ESC-RPM notches): HMC the blade count (fundamental to blade
  pass), MIN half the lowest fundamental at hover (not below PX4's 25 Hz: a notch near the
  loops' crossover lags them); EN is left 0 (rotortune cannot know whether the ESCs report
  rpm); the kernel runs them when on (a notch per motor and harmonic at its rotor's speed)
  and their cost is given as if on.
ArduPilot
  ``INS_HNTCH_*`` in throttle mode (no rpm telemetry assumed): FREQ the lowest fundamental at
  hover, REF the hover throttle (MOT_THST_HOVER as the kernel runs it), BW half of FREQ or
  the units' spread plus 10 Hz where that is wider, HMNCS the harmonics up to the blade pass
  (up to 4 in the kernel), ATT 40 dB. ``INS_GYRO_FILTER``: 0.3 of the lowest fundamental at
  hover (10 to 80 Hz), close to ArduPilot's own starting value by propeller size.

Then the margins of every loop with the proposal against without, and with each group alone
(notches, low-pass), on the loop the kernel runs (`tuning.margins`): what each filter costs,
before anyone flies.

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> p = propose_filters(load_vehicle("falcon-v5"))
>>> sorted(p["parameters"])[:4]
['IMU_DGYRO_CUTOFF', 'IMU_GYRO_CUTOFF', 'IMU_GYRO_DNF_BW', 'IMU_GYRO_DNF_EN']
>>> round(p["parameters"]["IMU_GYRO_NF0_FRQ"]), p["parameters"]["IMU_GYRO_NF1_FRQ"]
(145, 0.0)
>>> a = propose_filters(load_vehicle("kruk"), firmware="ardupilot")
>>> [a["parameters"][k] for k in ("INS_HNTCH_ENABLE", "INS_HNTCH_MODE", "INS_HNTCH_HMNCS")]
[1, 1, 3]
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rotortune.airframe.effectiveness import operating_point, rotor_frequencies
from rotortune.airframe.vehicle import Controller, Vehicle
from rotortune.control.gains import load_gains
from rotortune.control.layout import F0, F_GYRO_HZ, F_HOVER, G_CUTOFF, LOOPS, N_GAIN
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.dynamics.compile import gains_vector
from rotortune.sim.run import compiled
from rotortune.tuning.margins import hover_point
from rotortune.tuning.procedure import all_margins

MIN_BW_HZ, MAX_BW_HZ, BW_PAD_HZ = 10.0, 100.0, 10.0
#: the firmwares' default low-pass cutoffs (IMU_GYRO_CUTOFF, IMU_DGYRO_CUTOFF, INS_GYRO_FILTER)
PX4_GYRO_CUTOFF_HZ, PX4_DGYRO_CUTOFF_HZ, AP_GYRO_FILTER_HZ = 40.0, 30.0, 20.0
MIN_LPF_HZ = 10.0
PX4_DNF_MIN_HZ = 25.0


def hover_frequencies(vehicle: Vehicle, gains: np.ndarray | None = None) -> dict:
    """Per unit, its rotors' fundamental and blade-pass frequencies at hover at full and at
    empty battery (Hz; None where the speed is unknown).

    With `gains` (a gains vector) the hover duties are the ones that structure's mixer
    gives, found by running the kernel at hover (`tuning.margins.hover_point`): where the
    firmware's notches must sit. Without, the allocation's static optimum
    (`airframe.effectiveness.operating_point`), which no firmware flies exactly.
    """
    bat = vehicle.spec.battery
    out: dict = {u.name: {} for u in vehicle.units}
    for label, volts in (("full", bat.voltage_full_v), ("empty", bat.voltage_empty_v)):
        if gains is None:
            point = operating_point(vehicle, volts)
            for u, h in zip(vehicle.units, point.units):
                out[u.name][label] = rotor_frequencies(u, h.duty, volts)
            continue
        hz = hover_point(compiled(vehicle), gains, volts).rotor_hz
        for u in vehicle.units:
            f = None if u.rotors.speed is None else [float(hz[m]) for m in u.spec.motors]
            out[u.name][label] = {"hover_rotor_hz": f, "blade_pass_hz": None if f is None
                                  else [u.rotors.blades * x for x in f]}
    return out


def _band(values: list[float]) -> tuple[float, float]:
    lo, hi = min(values), max(values)
    width = min(max(hi - lo + BW_PAD_HZ, MIN_BW_HZ), MAX_BW_HZ)
    return round(0.5 * (lo + hi), 1), round(width, 1)


def _idle_frequencies(vehicle: Vehicle, volts: float) -> list[float]:
    """Each rotor's turning frequency at its idle duty (the lowest in flight), Hz."""
    out: list[float] = []
    for u in vehicle.units:
        hz = u.rotors.hz(u.idle_duty, volts)
        out += [f for f in hz or [] if f > 0]
    return out


def _lowpass_reason(value: float, now: float, share: float, low: float) -> str:
    """Why a low-pass cutoff: kept (already at most `share` of the lowest fundamental) or
    lowered to it."""
    if now and value >= round(now):
        return (f"kept at {now:g} Hz: at most {share:g} of the lowest fundamental at hover "
                f"({low:.0f} Hz)")
    return (f"{share:g} of the lowest fundamental at hover ({low:.0f} Hz)"
            + (f", down from {now:g} Hz" if now else ""))


def _px4_proposal(freqs: dict, fund, blade, idle, current: tuple[float, float],
                  vehicle: Vehicle, notes: list):
    nyquist = 0.5 * vehicle.spec.loop_rate_hz
    c0, w0 = _band(fund)
    params: dict[str, float] = {"IMU_GYRO_NF0_FRQ": c0, "IMU_GYRO_NF0_BW": w0}
    reasons = {"IMU_GYRO_NF0_FRQ": f"the rotors' fundamental at hover: {min(fund):.0f}-"
                                   f"{max(fund):.0f} Hz over the units and the battery",
               "IMU_GYRO_NF0_BW": f"their spread ({max(fund) - min(fund):.0f} Hz) + "
                                  f"{BW_PAD_HZ:g} Hz"}
    c1, w1 = _band(blade)
    if c1 + 0.5 * w1 < nyquist:
        params.update({"IMU_GYRO_NF1_FRQ": c1, "IMU_GYRO_NF1_BW": w1})
        reasons["IMU_GYRO_NF1_FRQ"] = (f"the blade-pass frequency at hover: {min(blade):.0f}-"
                                       f"{max(blade):.0f} Hz")
    else:
        params.update({"IMU_GYRO_NF1_FRQ": 0.0, "IMU_GYRO_NF1_BW": 20.0})
        reasons["IMU_GYRO_NF1_FRQ"] = (f"off: the blade-pass frequency ({min(blade):.0f}-"
                                       f"{max(blade):.0f} Hz) is at or above the "
                                       f"{vehicle.spec.loop_rate_hz:g} Hz loop's Nyquist "
                                       f"frequency, where this model cannot see it")
    low = min(fund)
    now_g, now_d = current
    gyro = float(round(max(MIN_LPF_HZ, min(now_g or PX4_GYRO_CUTOFF_HZ, 0.4 * low))))
    dgyro = float(round(max(MIN_LPF_HZ, min(now_d or PX4_DGYRO_CUTOFF_HZ, 0.3 * low))))
    params.update({"IMU_GYRO_CUTOFF": gyro, "IMU_DGYRO_CUTOFF": dgyro})
    reasons["IMU_GYRO_CUTOFF"] = _lowpass_reason(gyro, now_g, 0.4, low)
    reasons["IMU_DGYRO_CUTOFF"] = _lowpass_reason(dgyro, now_d, 0.3, low) + (
        ": the D term amplifies noise" if dgyro < (now_d or 0) else "")
    blades = max(u.rotors.blades for u in vehicle.units)
    dnf_min = float(round(max(PX4_DNF_MIN_HZ, 0.5 * low)))
    params.update({"IMU_GYRO_DNF_EN": 0, "IMU_GYRO_DNF_HMC": int(min(max(blades, 1), 7)),
                   "IMU_GYRO_DNF_MIN": dnf_min, "IMU_GYRO_DNF_BW": 15.0})
    reasons["IMU_GYRO_DNF_EN"] = ("set 1 (ESC RPM) where the ESCs report rpm (DShot "
                                  "telemetry): rotortune cannot know; the margins' esc-rpm "
                                  "column is their cost when on (the kernel runs them, a "
                                  "notch per motor and harmonic at its rotor's speed)")
    reasons["IMU_GYRO_DNF_HMC"] = f"fundamental to blade pass ({blades}-blade rotors)"
    reasons["IMU_GYRO_DNF_MIN"] = (
        f"half the lowest fundamental at hover ({low:.0f} Hz), not below PX4's "
        f"{PX4_DNF_MIN_HZ:g} Hz: a notch lower down (idle turns at "
        + (f"{min(idle):.0f} Hz" if idle else "an unknown speed")
        + ") would lag the loops near their crossover")
    groups = {"notches": [k for k in params if "_NF" in k],
              "low-pass": ["IMU_GYRO_CUTOFF", "IMU_DGYRO_CUTOFF"],
              "esc-rpm": [k for k in params if "_DNF_" in k]}
    notes.append("the filters run at the control loop rate here (PX4 filters the gyro at its "
                 "own, higher rate); the ESC-RPM notches follow each rotor's speed curve at "
                 "its duty (PX4 reads the ESCs' telemetry, a few milliseconds old)")
    return params, reasons, groups


def _ardupilot_proposal(freqs: dict, fund, blade, hover_throttle: float,
                        current_gyro: float, vehicle: Vehicle, notes: list):
    low, high = min(fund), max(fund)
    blades = max(u.rotors.blades for u in vehicle.units)
    harmonics = min(blades, 4)
    bw = round(min(max(0.5 * low, high - low + BW_PAD_HZ), 250.0), 1)
    params: dict[str, float] = {
        "INS_HNTCH_ENABLE": 1, "INS_HNTCH_MODE": 1, "INS_HNTCH_FREQ": round(low, 1),
        "INS_HNTCH_REF": round(hover_throttle, 3), "INS_HNTCH_BW": bw,
        "INS_HNTCH_HMNCS": (1 << harmonics) - 1, "INS_HNTCH_ATT": 40.0}
    reasons = {
        "INS_HNTCH_ENABLE": "the harmonic notch, on",
        "INS_HNTCH_MODE": "throttle-based tracking (no rpm telemetry assumed; 3 with ESC "
                          "telemetry)",
        "INS_HNTCH_FREQ": f"the lowest rotor fundamental at hover ({low:.0f}-{high:.0f} Hz over "
                          "the units and the battery)",
        "INS_HNTCH_REF": "the hover throttle (MOT_THST_HOVER as flown): the notch sits at FREQ "
                         "there and moves with sqrt(throttle / REF)",
        "INS_HNTCH_BW": ("half of FREQ" if bw == round(0.5 * low, 1) else
                         f"the units' spread ({high - low:.0f} Hz) + {BW_PAD_HZ:g} Hz, wider "
                         "than half of FREQ"),
        "INS_HNTCH_HMNCS": f"harmonics 1 to {harmonics}: fundamental to blade pass "
                           f"({blades}-blade rotors)",
        "INS_HNTCH_ATT": "ArduPilot's 40 dB: a hard notch"}
    gyro = float(round(min(max(MIN_LPF_HZ, 0.3 * low), 80.0)))
    params["INS_GYRO_FILTER"] = gyro
    reasons["INS_GYRO_FILTER"] = (
        f"0.3 of the lowest fundamental at hover ({low:.0f} Hz)"
        + (f", from {current_gyro:g} Hz" if current_gyro and current_gyro != gyro else "")
        + ": close to ArduPilot's own starting value by propeller size (289 D^-0.838 Hz, D "
        "in inches), which it follows as the rotor speed at hover falls with the propeller")
    if blades > 4:
        notes.append(f"{blades}-blade rotors: the kernel models the first 4 harmonics only")
    above = [h + 1 for h in range(harmonics) if (h + 1) * low >= 0.48 * vehicle.spec.loop_rate_hz]
    if above:
        notes.append("harmonic " + ", ".join(map(str, above)) + f" ({above[0] * low:.0f} Hz "
                     f"and up) at or above 0.48 of the {vehicle.spec.loop_rate_hz:g} Hz loop "
                     "rate: off in this model (ArduPilot notches at the gyro's own, higher "
                     "rate, where it is on)")
    if high - low > 0.25 * low:
        notes.append(f"the units' fundamentals spread {low:.0f}-{high:.0f} Hz: with ESC "
                     "telemetry, INS_HNTCH_OPTS bit 1 (one notch per motor) follows each")
    groups = {"notches": [k for k in params if k.startswith("INS_HNTCH")],
              "low-pass": ["INS_GYRO_FILTER"]}
    notes.append("the filters run at the control loop rate here (ArduPilot filters the gyro "
                 "at its own, higher rate); the notch's slew limit is not modelled")
    return params, reasons, groups


def propose_filters(vehicle: Vehicle, gains: Controller | None = None,
                    firmware: str | None = None) -> dict:
    """Gyro filters for `vehicle` (PX4's or ArduPilot's) and what each costs in margins.

    Parameters
    ----------
    vehicle : Vehicle
    gains : Controller, optional
        A PX4- or ArduPilot-structure controller to put them on (default the firmware's
        stock gains, completed for the vehicle).
    firmware : {"px4", "ardupilot"}, optional
        Default the structure of `gains`, else PX4.

    Returns
    -------
    dict
        ``parameters`` (name -> value), ``reasons`` (name -> why), ``groups`` (``notches``,
        ``low-pass``: their parameter names), ``units`` (name -> ``hover_rotor_hz`` and
        ``blade_pass_hz`` at full battery, and at ``empty``), ``margins`` (loop -> inner and
        outer GM/PM/delay margin ``without``, ``with`` all of them, and with each group
        alone), ``notes``.

    Raises
    ------
    InputError
        When no unit's rotor speed is known (no bench rpm fit and no ``rotor.kv_rpm_per_v``),
        or gains of another structure than the firmware.
    """

    firmware = firmware or (gains.structure if gains is not None and gains.structure in (
        "px4", "ardupilot") else "px4")
    if firmware not in ("px4", "ardupilot"):
        raise InputError(f"filters are proposed for px4 or ardupilot, not {firmware}",
                         parameter="firmware")
    base = gains if gains is not None else Controller(
        structure="px4" if firmware == "px4" else "ardupilot")
    if base.structure != firmware:
        raise InputError(f"the filters proposed are {firmware}'s: give {firmware}-structure "
                         f"gains, not {base.structure}", parameter="gains")
    g_base = gains_vector(base, vehicle)
    freqs = hover_frequencies(vehicle, g_base)  # at the hover the firmware's mixer flies
    fund = [f for u in freqs.values() for b in u.values() for f in (b["hover_rotor_hz"] or [])]
    blade = [f for u in freqs.values() for b in u.values() for f in (b["blade_pass_hz"] or [])]
    if not fund:
        raise InputError("no rotor speed is known for any unit: fit the unit models from "
                         "bench files with an rpm column, or give units[i].rotor.kv_rpm_per_v",
                         file=vehicle.path, field="units")
    notes: list[str] = []
    unknown = [n for n, u in freqs.items() if u["full"]["hover_rotor_hz"] is None]
    if unknown:
        notes.append(f"no rotor speed for {', '.join(unknown)}: its rotors are not in the "
                     "filters")
    now_gyro = float(g_base[F0 + F_GYRO_HZ])  # what flies now: given, derived or default
    if firmware == "px4":
        idle = _idle_frequencies(vehicle, vehicle.spec.battery.voltage_empty_v)
        now_d = float(g_base[LOOPS.index("roll") * N_GAIN + G_CUTOFF])
        params, reasons, groups = _px4_proposal(freqs, fund, blade, idle, (now_gyro, now_d),
                                                vehicle, notes)
    else:
        params, reasons, groups = _ardupilot_proposal(freqs, fund, blade,
                                                      float(g_base[F0 + F_HOVER]), now_gyro,
                                                      vehicle, notes)

    def with_params(names, extra=None) -> dict:
        ctl = base.model_copy(update={"params": {**(base.params or {}),
                                                 **{k: params[k] for k in names},
                                                 **(extra or {})}})
        return all_margins(vehicle, gains_vector(ctl, vehicle))

    without = all_margins(vehicle, g_base)
    runs = {"with": with_params(list(params))}
    # the ESC-RPM notches are proposed off (EN 0): their group is costed as if switched on
    runs.update({name: with_params(names, {"IMU_GYRO_DNF_EN": 1} if name == "esc-rpm" else None)
                 for name, names in groups.items()})
    margins = {loop: {part: {"without": _short(without[loop][part]),
                             **{k: _short(r[loop][part]) for k, r in runs.items()}}
                      for part in ("inner", "outer")} for loop in without}
    return {"vehicle": vehicle.name, "firmware": firmware, "parameters": params,
            "reasons": reasons, "groups": groups,
            "units": {n: {"hover_rotor_hz": u["full"]["hover_rotor_hz"],
                          "blade_pass_hz": u["full"]["blade_pass_hz"], "empty": u["empty"]}
                      for n, u in freqs.items()},
            "margins": margins, "notes": notes}


def write_notched_gains(proposal: dict, gains: Controller | None, path) -> Path:
    """A gains file (``controller:`` in the proposal's firmware structure) of `gains`
    (default the firmware's stock) with the proposal's filters set, for ``rotortune
    export``; written atomically and read back before it is kept."""
    import yaml

    firmware = proposal.get("firmware", "px4")
    base = gains if gains is not None else Controller(
        structure="px4" if firmware == "px4" else "ardupilot")
    params = {**(base.params or {}), **proposal["parameters"]}
    doc = {"controller": {"structure": firmware,
                          "params": {k: float(v) for k, v in params.items()}}}
    path = Path(path)
    text = (f"# {proposal['vehicle']}: {firmware} gains with the gyro filters rotortune "
            "filters proposed\n" + yaml.safe_dump(doc, sort_keys=False))
    write_text_atomic(path, text)
    load_gains(path)  # a file export can read
    return path


def _short(m: dict) -> dict:
    return {k: m.get(k) for k in ("gain_margin_db", "phase_margin_deg", "delay_margin_s",
                                  "ok", "corner")}


__all__ = ["hover_frequencies", "propose_filters", "write_notched_gains"]
