"""The gyro's vibration spectrum of a spool-up or tethered hover against throttle, its peaks,
and the rotor harmonics the vehicle's speed curves predict for them.

The gyro blocks of a `rotortune.logs.vibration.VibrationLog` are cut into Hann-windowed
segments of `nperseg` samples with half overlap (`scipy.signal.spectrogram`, one-sided PSD
density, rad²/s²/Hz per axis); each segment gets the motors' mean duty over its span (the log's
throttle turned into duties, `log_duties`) and the battery voltage. Segments are grouped by
the mean duty of all motors (`bin_width` wide bins); a bin's PSD is the mean of its
segments' periodograms, which is Welch's estimate (`scipy.signal.welch`) over those segments.

Peaks (`find_peaks` of the three axes' summed PSD in dB, placed between bins by the
parabola through the peak's bin and its neighbours) count where their prominence is at
least `PROMINENCE_DB` (a factor of 10 in power over the higher of the two troughs that
separate them from a higher peak) and they stand as much above the noise floor (the running
median of the dB spectrum over `FLOOR_HZ`: a prominence alone lets the deep troughs of a
spectrum averaged over few segments make noise look like peaks), between `F_MIN_HZ` and
0.95 x Nyquist, the `MAX_PEAKS` most prominent a bin.

Each unit's rotors are predicted at the bin's duties: order 1 (the fundamental: the rotor's
turning frequency from its speed curve), the blade count (blade pass) and twice it; a
prediction's band runs over the duties of the bin's segments (5th to 95th percentile). A
peak matches the nearest prediction whose band, widened by two frequency
bins and `MATCH_SHARE` of its frequency (what a bench speed fit may be off by), holds it;
the others are reported unmatched.

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> v = load_vehicle("falcon-v5")
>>> [(p["rotor"], p["harmonic"], round(p["hz"], 1))
...  for p in predicted_harmonics(v.units[0], [0.5, 0.5], 16.8)][:3]
... # doctest: +NORMALIZE_WHITESPACE
[('front-right lower', 'fundamental', 114.7), ('front-right upper', 'fundamental', 114.7),
 ('front-right lower', 'blade pass', 229.4)]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rotortune.airframe.effectiveness import operating_point
from rotortune.airframe.vehicle import Unit, Vehicle
from rotortune.bench.speed import speed_at
from rotortune.core.errors import InputError
from rotortune.core.plotting import write_figure_atomic
from rotortune.firmware.ardupilot import thrust_to_actuator
from rotortune.firmware.px4 import command_to_duty, thrust_to_command
from rotortune.logs.vibration import VibrationLog, read_vibration_log
from rotortune.tuning.vibration_figure import vibration_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: the peak rule: prominence in dB of the summed PSD, and height over its running median
#: (`FLOOR_HZ` wide), lowest frequency, most peaks per bin
PROMINENCE_DB = 10.0
FLOOR_HZ = 50.0
F_MIN_HZ = 10.0
MAX_PEAKS = 8
#: a prediction's band is widened by this share of its frequency (and two PSD bins) to match
MATCH_SHARE = 0.05
#: default throttle bin width (duty) and the fewest segments a bin needs; a harmonic whose
#: predicted band in a bin is wider than SMEAR_BINS frequency bins is said to be smeared
BIN_WIDTH = 0.05
MIN_SEGMENTS = 3
SMEAR_BINS = 4
#: segments are the smallest power of two of samples that resolves this finely (or the
#: longest block's largest power of two, where shorter)
RESOLUTION_HZ = 2.0


def rotor_labels(unit: Unit) -> list[str]:
    """The name of each rotor of `unit`: the unit's, or ``<unit> upper`` / ``lower``."""
    if unit.model.n_motors == 1:
        return [unit.name]
    return [f"{unit.name} {p}" for p in ("upper", "lower")][:unit.model.n_motors]


def harmonic_orders(blades: int) -> list[tuple[int, str]]:
    """``(order, name)`` of the rotor harmonics compared: 1, the blade count and twice it."""
    names = {1: "fundamental", blades: "blade pass", 2 * blades: "2x blade pass"}
    return sorted(names.items())


def rotor_hz(unit: Unit, motor: int, duty, voltage_v) -> np.ndarray | None:
    """Turning frequency (Hz) of rotor `motor` (0, or 1 for a coaxial lower) of `unit` at
    duties and voltages (arrays broadcast), from its speed curve; None without one."""
    if unit.rotors.speed is None:
        return None
    d, v = np.broadcast_arrays(np.asarray(duty, float), np.asarray(voltage_v, float))
    return np.asarray(speed_at(unit.rotors.speed[motor], d.ravel(), v.ravel()),
                      float).reshape(d.shape) / (2 * math.pi)


def predicted_harmonics(unit: Unit, duty, voltage_v: float) -> list[dict]:
    """Every rotor harmonic of `unit` at its motors' duties (one per motor) and a voltage:
    ``rotor``, ``order``, ``harmonic``, ``hz``; empty where the speed is unknown."""
    out = []
    for m, label in enumerate(rotor_labels(unit)):
        f = rotor_hz(unit, m, duty[m], voltage_v)
        if f is None:
            continue
        for order, name in harmonic_orders(unit.rotors.blades):
            out.append({"unit": unit.name, "rotor": label, "order": order, "harmonic": name,
                        "hz": float(order * f)})
    out.sort(key=lambda p: (p["order"], p["rotor"]))
    return out


# --------------------------------------------------------------------------- log -> duties
def log_duties(vehicle: Vehicle, log: VibrationLog) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The log's throttle as each vehicle motor's duty: ``(time_s, duty (m, n_motors),
    notes)``.

    PWM (us) over the vehicle's ``pwm_us`` range; PX4 ``actuator_motors`` commands through
    the log's ``PWM_MAIN_MINn/MAXn`` (else the vehicle's idle duties); a collective thrust
    (PX4 ``vehicle_thrust_setpoint``, ArduPilot ``CTUN.ThO``) through the firmware's thrust
    curve (``THR_MDL_FAC``; ``MOT_THST_EXPO``, ``MOT_SPIN_MIN/MAX``, battery scaling) to one
    duty for every motor. Column i is motor output i; a NaN command (disarmed) is duty 0.
    """
    th = log.throttle
    n = vehicle.n_motors
    lo, hi = vehicle.spec.pwm_us.min, vehicle.spec.pwm_us.max
    notes = []
    vals = np.asarray(th.values, float)
    if th.kind == "thrust":
        t = np.nan_to_num(vals[:, 0])
        p = log.parameters
        if log.format == "dataflash":
            volts = (np.interp(th.time_s, *log.voltage) if log.voltage is not None
                     else vehicle.spec.battery.voltage_full_v)
            duty = thrust_to_actuator(t, p.get("MOT_THST_EXPO", 0.65), volts,
                                      p.get("MOT_BAT_VOLT_MAX", 0.0),
                                      p.get("MOT_BAT_VOLT_MIN", 0.0),
                                      p.get("MOT_SPIN_MIN", 0.15), p.get("MOT_SPIN_MAX", 0.95))
            rule = "ArduPilot's thrust curve (MOT_THST_EXPO, MOT_SPIN_MIN/MAX)"
        else:
            u = thrust_to_command(p.get("THR_MDL_FAC", 0.0), np.clip(t, 0.0, 1.0))
            duty = command_to_duty(u, float(np.mean(vehicle.idle_duty)))
            rule = "PX4's thrust model (THR_MDL_FAC) from the motors' mean idle"
        notes.append(f"throttle from the collective thrust {th.source}: every motor at one "
                     f"duty by {rule}; attitude corrections between motors are not seen")
        return th.time_s, np.repeat(np.asarray(duty, float)[:, None], n, axis=1), notes
    if th.kind == "pwm_us":
        duty = (vals - lo) / (hi - lo)
        live = vals[np.isfinite(vals) & (vals > 0)]
        odd = float(np.mean((live < 500) | (live > 2500))) if live.size else 0.0
        if odd > 0.05:
            notes.append(f"{odd:.0%} of {th.source}'s nonzero values lie outside 500-2500 us: "
                         "not PWM pulse widths (DShot outputs?), so the duties read from them "
                         "are wrong")
        rng = (f"MOT_PWM_MIN/MAX {log.parameters.get('MOT_PWM_MIN'):g}-"
               f"{log.parameters.get('MOT_PWM_MAX'):g} us"
               if log.parameters.get("MOT_PWM_MIN", 0) > 0
               and log.parameters.get("MOT_PWM_MAX", 0) > 0 else None)
        if rng and (log.parameters["MOT_PWM_MIN"], log.parameters["MOT_PWM_MAX"]) != (lo, hi):
            notes.append(f"the log's {rng} differ from the vehicle's pwm_us {lo:g}-{hi:g} us: "
                         "duty is read over the vehicle's (the bench's) range")
    elif th.kind == "command":
        duty = np.empty_like(vals)
        missing = []
        for j, o in enumerate(th.outputs):
            pmin = log.parameters.get(f"PWM_MAIN_MIN{o + 1}")
            pmax = log.parameters.get(f"PWM_MAIN_MAX{o + 1}")
            if pmin is not None and pmax is not None and pmax > pmin:
                duty[:, j] = (pmin + vals[:, j] * (pmax - pmin) - lo) / (hi - lo)
            else:
                idle = vehicle.idle_duty[o] if o < n else float(np.mean(vehicle.idle_duty))
                duty[:, j] = idle + (1 - idle) * vals[:, j]
                missing.append(o + 1)
        if missing:
            notes.append(f"no PWM_MAIN_MIN/MAXn in the log for outputs "
                         f"{', '.join(map(str, missing))}: their commands span the vehicle's "
                         "idle duty to full")
    else:
        duty = vals.copy()
    duty = np.clip(np.nan_to_num(duty, nan=0.0), 0.0, 1.0)
    out = np.full((duty.shape[0], n), np.nan)
    for j, o in enumerate(th.outputs):
        if o < n:
            out[:, o] = duty[:, j]
    absent = [m for m in range(n) if np.all(np.isnan(out[:, m]))]
    if len(absent) == n:
        raise InputError(f"the throttle ({th.source}) has no column for the vehicle's motor "
                         f"outputs 0-{n - 1}", file=log.source)
    if absent:
        mean = np.nanmean(out, axis=1)
        for m in absent:
            out[:, m] = mean
        notes.append(f"motor outputs {', '.join(map(str, absent))} not in the log: taken at "
                     "the mean duty of the others")
    notes.append(f"throttle from {th.source}: column i is the vehicle's motor output i")
    return th.time_s, out, notes


# ------------------------------------------------------------------------------ analysis
@dataclass
class VibrationAnalysis:
    """The spectrum of a recording against throttle, its peaks and the rotors' harmonics.

    Attributes
    ----------
    vehicle : Vehicle
    log : VibrationLog
    frequency_hz : ndarray (nf,)
    nperseg : int
        Samples per segment (the resolution is ``rate / nperseg``).
    segment_time_s : ndarray (s,)
        Each segment's middle.
    segment_block : ndarray (s,) of int
        The gyro block each segment comes from.
    psd : ndarray (s, nf, 3)
        Each segment's periodogram per axis, rad²/s²/Hz.
    duty : ndarray (s, n_motors)
        Each motor's mean duty over each segment.
    voltage_v : ndarray (s,)
    bins : list of dict
        Per throttle bin (see `to_dict`), with ``psd`` (nf, 3) arrays.
    notes : list of str
    hover : dict
        The hover throttle and what its bin matched (``fundamental_hz``, ``blade_pass_hz``
        measured, ``predicted_*``), ``bin`` None where no bin holds it.
    """

    vehicle: Vehicle
    log: VibrationLog
    frequency_hz: np.ndarray
    nperseg: int
    segment_time_s: np.ndarray
    segment_block: np.ndarray
    psd: np.ndarray
    duty: np.ndarray
    voltage_v: np.ndarray
    bins: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    hover: dict = field(default_factory=dict)

    @property
    def resolution_hz(self) -> float:
        return float(self.frequency_hz[1] - self.frequency_hz[0])

    @property
    def throttle(self) -> np.ndarray:
        """Each segment's mean duty over all motors (the throttle axis)."""
        return self.duty.mean(axis=1)

    def predictions(self, duty: np.ndarray, voltage_v) -> list[dict]:
        """Every unit's harmonics along duties ``(k, n_motors)`` and voltages ``(k,)``:
        ``unit``, ``rotor``, ``order``, ``harmonic``, ``hz`` (k,)."""
        out = []
        for u in self.vehicle.units:
            for m, label in enumerate(rotor_labels(u)):
                f = rotor_hz(u, m, duty[:, u.spec.motors[m]], voltage_v)
                if f is None:
                    continue
                for order, name in harmonic_orders(u.rotors.blades):
                    out.append({"unit": u.name, "rotor": label, "order": order,
                                "harmonic": name, "hz": order * f})
        return out

    def to_dict(self) -> dict:
        """JSON-safe: the log, the method, per bin its PSD (summed over the axes), peaks
        (matched with their harmonic, or not), predictions, and notes."""
        def r(x, nd=3):
            return None if x is None or not math.isfinite(x) else round(float(x), nd)

        bins = []
        for b in self.bins:
            bins.append({k: v for k, v in b.items() if k != "psd"}
                        | {"psd_rad2_s2_hz": [float(f"{x:.4g}") for x in b["psd"].sum(axis=1)]})
        log = self.log
        return {
            "vehicle": self.vehicle.name, "log": str(log.source), "format": log.format,
            "gyro": log.gyro_source, "rate_hz": r(log.rate_hz, 2),
            "samples": log.samples, "blocks": len(log.blocks),
            "throttle": log.throttle.source,
            "segment_samples": self.nperseg, "resolution_hz": r(self.resolution_hz, 6),
            "segments": int(self.segment_time_s.size),
            "peak_rule": {"prominence_db": PROMINENCE_DB, "floor_hz": FLOOR_HZ,
                          "min_hz": F_MIN_HZ,
                          "max_hz": r(0.95 * 0.5 * log.rate_hz, 1), "max_peaks": MAX_PEAKS,
                          "match": f"within the predicted band widened by 2 PSD bins and "
                                   f"{MATCH_SHARE:.0%} of the frequency"},
            "frequency_hz": [r(f, 4) for f in self.frequency_hz],
            "bins": bins,
            "hover": dict(self.hover),
            "notes": list(self.notes),
        }

    def figure(self) -> Figure:
        """The spectrogram over time with the predicted harmonics drawn over it, the throttle
        below it, and the PSD against throttle with the harmonics and the peaks found."""

        return vibration_figure(self)


def _refined(f: np.ndarray, db: np.ndarray, i: int) -> float:
    """A peak's frequency between PSD bins: the vertex of the parabola through the dB values
    of bin `i` and its neighbours (within half a bin)."""
    if i <= 0 or i >= f.size - 1:
        return float(f[i])
    a, b, c = db[i - 1], db[i], db[i + 1]
    den = a - 2 * b + c
    shift = 0.0 if den >= 0 else float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))
    return float(f[i] + shift * (f[1] - f[0]))


def analyse_vibration(vehicle: Vehicle, log: VibrationLog, *, bin_width: float = BIN_WIDTH,
                      nperseg: int | None = None) -> VibrationAnalysis:
    """The spectrum of `log` against throttle, its peaks and the harmonics they match.

    Parameters
    ----------
    vehicle : Vehicle
        Its units' rotor speed curves predict the harmonics.
    log : VibrationLog
    bin_width : float
        Throttle bin width, in duty (0..1).
    nperseg : int, optional
        Samples per segment; default the largest power of two no finer than
        `RESOLUTION_HZ` that the longest block holds.

    Raises
    ------
    InputError
        When no gyro block is as long as one segment.
    """
    from scipy.ndimage import median_filter
    from scipy.signal import find_peaks, spectrogram

    rate = log.rate_hz
    longest = max(b.n for b in log.blocks)
    if nperseg is None:
        nperseg = 2 ** int(math.ceil(math.log2(rate / RESOLUTION_HZ)))
        while nperseg > longest:
            nperseg //= 2
    if nperseg < 16 or nperseg > longest:
        raise InputError(f"the gyro's longest block holds {longest} samples: too short for "
                         f"segments of {nperseg}", file=log.source)
    notes = []
    t_th, duty_th, duty_notes = log_duties(vehicle, log)
    notes += duty_notes
    times, blocks, psds, duties, volts = [], [], [], [], []
    skipped = 0
    for k, b in enumerate(log.blocks):
        if b.n < nperseg:
            skipped += 1
            continue
        if abs(b.rate_hz - rate) > 0.01 * rate:
            skipped += 1  # another rate (a second sensor setting): another frequency grid
            continue
        f, t, sxx = spectrogram(b.xyz_rad_s.T, fs=rate, window="hann", nperseg=nperseg,
                                noverlap=nperseg // 2, detrend="constant", scaling="density",
                                mode="psd")
        mid = b.t0_s + t
        half = 0.5 * nperseg / rate
        grid = mid[:, None] + np.linspace(-half, half, 9)[None, :]
        d = np.stack([np.interp(grid, t_th, duty_th[:, m]).mean(axis=1)
                      for m in range(duty_th.shape[1])], axis=1)
        times.append(mid)
        blocks.append(np.full(mid.size, k))
        psds.append(np.moveaxis(sxx, 0, -1).transpose(1, 0, 2))  # (s, nf, 3)
        duties.append(d)
        volts.append(np.interp(mid, *log.voltage) if log.voltage is not None
                     else np.full(mid.size, vehicle.spec.battery.voltage_full_v))
    if not times:
        raise InputError(f"no gyro block at the recording's rate ({rate:.1f} Hz) holds a "
                         f"segment of {nperseg} samples", file=log.source)
    if skipped:
        notes.append(f"{skipped} gyro blocks shorter than a segment ({nperseg} samples) or at "
                     "another rate left out")
    if log.voltage is None:
        notes.append(f"no battery voltage in the log: the predictions take the full battery "
                     f"({vehicle.spec.battery.voltage_full_v:g} V)")
    if any(u.rotors.speed is None for u in vehicle.units):
        unknown = [u.name for u in vehicle.units if u.rotors.speed is None]
        notes.append(f"no rotor speed for {', '.join(unknown)} (no bench rpm fit, no "
                     "rotor.kv_rpm_per_v): their harmonics are not predicted")
    res = VibrationAnalysis(vehicle, log, f, nperseg, np.concatenate(times),
                            np.concatenate(blocks), np.concatenate(psds),
                            np.concatenate(duties), np.concatenate(volts), notes=notes)
    df = res.resolution_hz
    floor_bins = max(9, 2 * int(0.5 * FLOOR_HZ / df) + 1)
    band = (f >= F_MIN_HZ) & (f <= 0.95 * 0.5 * rate)
    throttle = res.throttle
    edges_lo = math.floor(throttle.min() / bin_width + 1e-9)
    edges_hi = math.floor(throttle.max() / bin_width + 1e-9)
    thin = slow = smeared = 0
    for k in range(edges_lo, edges_hi + 1):
        lo, hi = k * bin_width, (k + 1) * bin_width
        sel = (throttle >= lo - 1e-12) & (throttle < hi - 1e-12)
        if k == edges_hi:
            sel |= throttle >= hi - 1e-12
        if sel.sum() < MIN_SEGMENTS:
            thin += int(sel.any())
            continue
        psd = res.psd[sel].mean(axis=0)
        total_db = 10 * np.log10(psd.sum(axis=1) + 1e-30)
        idx = np.nonzero(band)[0]
        floor_db = median_filter(total_db, size=floor_bins, mode="nearest")
        pk, props = find_peaks(total_db[idx], prominence=PROMINENCE_DB,
                               height=floor_db[idx] + PROMINENCE_DB)
        order = np.argsort(props["prominences"])[::-1][:MAX_PEAKS]
        axis_db = 10 * np.log10(psd + 1e-30)  # (nf, 3)
        peaks = sorted(((_refined(f, total_db, i), float(total_db[i]), float(prom),
                         [round(float(x), 1) for x in axis_db[i]])
                        for prom, i in ((props["prominences"][o], idx[pk[o]]) for o in order)),
                       key=lambda x: x[0])
        d_sel = res.duty[sel]
        v_med = float(np.median(res.voltage_v[sel]))
        q = np.percentile(d_sel, [5, 50, 95], axis=0)  # (3, n_motors)
        preds = res.predictions(q, np.full(3, v_med))
        predicted = [{"unit": p["unit"], "rotor": p["rotor"], "harmonic": p["harmonic"],
                      "order": p["order"], "hz": round(float(p["hz"][1]), 2),
                      "low_hz": round(float(min(p["hz"][0], p["hz"][2])), 2),
                      "high_hz": round(float(max(p["hz"][0], p["hz"][2])), 2)}
                     for p in preds if max(p["hz"][0], p["hz"][2]) >= F_MIN_HZ]
        slow += len(preds) - len(predicted)
        matched, unmatched = [], []
        for fp, level, prom, axes in peaks:
            cands = []
            for p in predicted:
                tol = 2 * df + MATCH_SHARE * p["hz"]
                if p["low_hz"] - tol <= fp <= p["high_hz"] + tol:
                    cands.append((abs(fp - p["hz"]), p))
            peak = {"hz": round(fp, 2), "level_db": round(level, 1),
                    "prominence_db": round(prom, 1), "axes_db": axes}
            if not cands:
                unmatched.append(peak)
                continue
            cands.sort(key=lambda c: c[0])
            best = cands[0][1]
            also = sorted({c[1]["rotor"] for c in cands[1:]
                           if c[1]["order"] == best["order"]} - {best["rotor"]})
            matched.append(peak | {"unit": best["unit"], "rotor": best["rotor"],
                                   "harmonic": best["harmonic"], "order": best["order"],
                                   "predicted_hz": best["hz"],
                                   "error_hz": round(fp - best["hz"], 2),
                                   "also": also})
        sweep = max((p["high_hz"] - p["low_hz"] for p in predicted), default=0.0)
        smeared += sweep > SMEAR_BINS * df
        res.bins.append({
            "throttle_low": round(lo, 4), "throttle_high": round(hi, 4),
            "sweep_hz": round(sweep, 2),
            "throttle_mean": round(float(throttle[sel].mean()), 4),
            "segments": int(sel.sum()),
            "duration_s": round(float(sel.sum()) * nperseg / 2 / rate, 2),
            "voltage_v": round(v_med, 2),
            "peaks": [{"hz": round(a, 2), "level_db": round(b, 1), "prominence_db": round(c, 1),
                       "axes_db": x} for a, b, c, x in peaks],
            "matched": matched, "unmatched": unmatched, "predicted": predicted,
            "psd": psd})
    res.hover = _at_hover(vehicle, res, bin_width)
    if thin:
        notes.append(f"{thin} throttle bins with fewer than {MIN_SEGMENTS} segments left out")
    if smeared:
        notes.append(f"in {smeared} throttle bins a harmonic sweeps more than {SMEAR_BINS} "
                     "frequency bins (the throttle moved within the bin): its power is spread "
                     "and a weak one may not stand out; hold each throttle a few seconds, or "
                     "make the bins narrower")
    if slow:
        notes.append(f"{slow} rotor harmonics below {F_MIN_HZ:g} Hz (rotors stopped or "
                     "barely turning at the bin's duty) not predicted")
    if not res.bins:
        notes.append("no throttle bin holds enough of the recording for a spectrum")
    return res


def _at_hover(vehicle: Vehicle, res: VibrationAnalysis, bin_width: float) -> dict:
    """The hover throttle (the motors' mean hover duty at the recording's median voltage)
    and the bin holding it: its matched fundamentals and blade passes, measured and
    predicted (what the notches are set on)."""

    volts = float(np.median(res.voltage_v))
    point = operating_point(vehicle, volts)
    duty = np.zeros(vehicle.n_motors)
    for u, h in zip(vehicle.units, point.units):
        duty[list(u.spec.motors)] = h.duty
    th = float(duty.mean())
    out: dict = {"throttle": round(th, 4), "voltage_v": round(volts, 2),
                 "can_hover": bool(point.can_hover), "bin": None}
    for k, b in enumerate(res.bins):
        if b["throttle_low"] - 1e-9 <= th < b["throttle_high"]:
            out["bin"] = k
            for name in ("fundamental", "blade pass"):
                got = [p for p in b["matched"] if p["harmonic"] == name]
                key = "fundamental" if name == "fundamental" else "blade_pass"
                out[f"{key}_hz"] = [p["hz"] for p in got]
                out[f"predicted_{key}_hz"] = [p["predicted_hz"] for p in got]
    if out["bin"] is None:
        res.notes.append(f"the recording has no throttle bin at the hover throttle "
                         f"({th:.3f} duty at {volts:.1f} V): the notches cannot be checked "
                         "against it")
    return out


def vibration_analysis(vehicle: Vehicle, log_path: str | Path, columns=None, *,
                       figure: str | Path | None = None,
                       bin_width: float = BIN_WIDTH) -> dict:
    """Read a spool-up recording, analyse it against `vehicle`'s rotors, optionally write the
    figure (PNG, atomically); the JSON-safe result (`VibrationAnalysis.to_dict`, with
    ``figure`` where written).

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> r = vibration_analysis(load_vehicle("kruk"), "spoolup.ulg")  # doctest: +SKIP
    >>> [(p["hz"], p["rotor"], p["harmonic"]) for p in r["bins"][3]["matched"]]  # doctest: +SKIP
    """

    res = analyse_vibration(vehicle, read_vibration_log(log_path, columns), bin_width=bin_width)
    out = res.to_dict()
    out["notes"] = list(res.log.notes) + out["notes"]
    if figure is not None:
        out["figure"] = str(write_figure_atomic(res.figure(), figure))
    return out


__all__ = ["BIN_WIDTH", "FLOOR_HZ", "F_MIN_HZ", "MATCH_SHARE", "MAX_PEAKS", "PROMINENCE_DB",
           "VibrationAnalysis", "analyse_vibration", "harmonic_orders", "log_duties",
           "predicted_harmonics", "rotor_hz", "rotor_labels", "vibration_analysis"]
