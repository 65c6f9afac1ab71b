"""Gyro notches set before the first flight, from the rotors' frequencies, with their cost.

Every rotor's turning frequency at its hover duty, at full and empty battery, comes from the
bench's rpm fit (`rotortune.airframe.effectiveness.rotor_frequencies`). The proposal, for
PX4's static notches (the ones the kernel runs, `rotortune.dynamics.kernel`):

- ``IMU_GYRO_NF0_FRQ``: the middle of the rotors' fundamentals at hover (all units, both
  battery levels); ``IMU_GYRO_NF0_BW``: their spread plus 10 Hz (at least 10, at most 100).
- ``IMU_GYRO_NF1_FRQ`` / ``_BW``: the same for the blade-pass frequencies, where they lie
  below the loop's Nyquist frequency (the kernel filters at the loop rate; above it the
  notch is left off and said so).

Then the margins of every loop with the notches on against without (`tuning.margins`, the
loop the kernel runs): what the notches cost, before anyone flies.

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> p = propose_filters(load_vehicle("falcon-v5"))
>>> sorted(p["parameters"])
['IMU_GYRO_NF0_BW', 'IMU_GYRO_NF0_FRQ', 'IMU_GYRO_NF1_BW', 'IMU_GYRO_NF1_FRQ']
>>> round(p["parameters"]["IMU_GYRO_NF0_FRQ"]), p["parameters"]["IMU_GYRO_NF1_FRQ"]
(145, 0.0)
"""
from __future__ import annotations

from pathlib import Path

from rotortune.airframe.effectiveness import operating_point, rotor_frequencies
from rotortune.airframe.vehicle import Controller, Vehicle
from rotortune.core.errors import InputError

MIN_BW_HZ, MAX_BW_HZ, BW_PAD_HZ = 10.0, 100.0, 10.0


def hover_frequencies(vehicle: Vehicle) -> dict:
    """Per unit, its rotors' fundamental and blade-pass frequencies at hover at full and at
    empty battery (Hz; None where the speed is unknown)."""
    bat = vehicle.spec.battery
    out: dict = {u.name: {} for u in vehicle.units}
    for label, volts in (("full", bat.voltage_full_v), ("empty", bat.voltage_empty_v)):
        point = operating_point(vehicle, volts)
        for u, h in zip(vehicle.units, point.units):
            f = rotor_frequencies(u, h.duty, volts)
            out[u.name][label] = f
    return out


def _band(values: list[float]) -> tuple[float, float]:
    lo, hi = min(values), max(values)
    width = min(max(hi - lo + BW_PAD_HZ, MIN_BW_HZ), MAX_BW_HZ)
    return round(0.5 * (lo + hi), 1), round(width, 1)


def propose_filters(vehicle: Vehicle, gains: Controller | None = None) -> dict:
    """PX4's static gyro notches for `vehicle` and what they cost in margins.

    Parameters
    ----------
    vehicle : Vehicle
    gains : Controller, optional
        A PX4-structure controller to put them on (default PX4's stock gains, completed
        for the vehicle).

    Returns
    -------
    dict
        ``parameters`` (name -> value), ``reasons`` (name -> why), ``units`` (name ->
        ``hover_rotor_hz`` and ``blade_pass_hz`` at full battery, and at ``empty``),
        ``margins`` (loop -> inner and outer GM/PM/delay margin without and with the
        notches), ``notes``.

    Raises
    ------
    InputError
        When no unit's rotor speed is known (no bench rpm fit and no ``rotor.kv_rpm_per_v``).
    """
    from rotortune.dynamics.compile import gains_vector
    from rotortune.tuning.procedure import all_margins

    freqs = hover_frequencies(vehicle)
    fund = [f for u in freqs.values() for b in u.values() for f in (b["hover_rotor_hz"] or [])]
    blade = [f for u in freqs.values() for b in u.values() for f in (b["blade_pass_hz"] or [])]
    if not fund:
        raise InputError("no rotor speed is known for any unit: fit the unit models from "
                         "bench files with an rpm column, or give units[i].rotor.kv_rpm_per_v",
                         file=vehicle.path, field="units")
    nyquist = 0.5 * vehicle.spec.loop_rate_hz
    notes = []
    unknown = [n for n, u in freqs.items() if u["full"]["hover_rotor_hz"] is None]
    if unknown:
        notes.append(f"no rotor speed for {', '.join(unknown)}: its rotors are not in the "
                     "notches")
    c0, w0 = _band(fund)
    params = {"IMU_GYRO_NF0_FRQ": c0, "IMU_GYRO_NF0_BW": w0}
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
    base = gains if gains is not None else Controller(structure="px4")
    if base.structure != "px4":
        raise InputError(f"the notches proposed are PX4's: give PX4-structure gains, not "
                         f"{base.structure}", field="--gains")
    with_notch = base.model_copy(update={"params": {**(base.params or {}), **params}})
    without = all_margins(vehicle, gains_vector(base, vehicle))
    notched = all_margins(vehicle, gains_vector(with_notch, vehicle))
    margins = {loop: {part: {"without": _short(without[loop][part]),
                             "with": _short(notched[loop][part])}
                      for part in ("inner", "outer")} for loop in without}
    notes.append("the notches run at the control loop rate here (PX4 filters at the gyro's "
                 "own, higher rate); the dynamic (ESC-rpm) notches and ArduPilot's are not "
                 "modelled yet")
    return {"vehicle": vehicle.name, "firmware": "px4", "parameters": params,
            "reasons": reasons,
            "units": {n: {"hover_rotor_hz": u["full"]["hover_rotor_hz"],
                          "blade_pass_hz": u["full"]["blade_pass_hz"], "empty": u["empty"]}
                      for n, u in freqs.items()},
            "margins": margins, "notes": notes}


def write_notched_gains(proposal: dict, gains: Controller | None, path) -> Path:
    """A gains file (``controller:`` in PX4's structure) of `gains` (default PX4's stock)
    with the proposal's notches set, for ``rotortune export``; written atomically and read
    back before it is kept."""
    import yaml

    from rotortune.control.gains import load_gains
    from rotortune.core.files import write_text_atomic

    base = gains if gains is not None else Controller(structure="px4")
    params = {**(base.params or {}), **proposal["parameters"]}
    doc = {"controller": {"structure": "px4", "params": {k: float(v) for k, v in params.items()}}}
    path = Path(path)
    text = (f"# {proposal['vehicle']}: PX4 gains with the gyro notches rotortune filters "
            "proposed\n" + yaml.safe_dump(doc, sort_keys=False))
    write_text_atomic(path, text)
    load_gains(path)  # a file export can read
    return path


def _short(m: dict) -> dict:
    return {k: m.get(k) for k in ("gain_margin_db", "phase_margin_deg", "delay_margin_s",
                                  "ok", "corner")}


__all__ = ["hover_frequencies", "propose_filters", "write_notched_gains"]
