"""Synthetic spool-up recordings with known rotor frequencies, written as CSV, PX4 ULog
(``sensor_gyro_fifo``) and ArduPilot DataFlash (batch sampler ``ISBH``/``ISBD``).

The gyro is the sum of sines at every rotor's turning frequency and twice it (the blade pass
of two-bladed rotors), phase-integrated so they follow the throttle, plus a frame resonance at
a fixed frequency no rotor turns at, plus white noise. The true frequencies come from each
unit's `Rotors.hz` (the airframe's scalar speed curve) times `speed_factor`: 1 makes the
vehicle's prediction true, other values a rotor that turns faster than predicted.
The ULog and DataFlash files are written message by message, as the readers' doctests do.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Spoolup:
    time_s: np.ndarray        # (n,)
    gyro: np.ndarray          # (n, 3) rad/s
    duty: np.ndarray          # (n, n_motors)
    voltage_v: float
    fs: float
    levels: list[float]
    #: per level: rotor label -> (fundamental Hz, blade pass Hz), the truth
    truth: list[dict[str, tuple[float, float]]]
    resonance_hz: float


def spoolup(vehicle, levels=(0.325, 0.425, 0.525, 0.625, 0.725), hold_s: float = 3.0,
            fs: float = 2000.0, voltage_v: float | None = None, speed_factor: float = 1.0,
            lower_offset: float = 0.0, resonance_hz: float = 23.0, noise: float = 0.002,
            seed: int = 0, offsets: dict[str, float] | None = None) -> Spoolup:
    """A stair spool-up: each level held `hold_s`; a coaxial lower motor at `lower_offset`
    more duty than its upper; the motors of a unit named in `offsets` that much above."""
    rng = np.random.default_rng(seed)
    v = vehicle.spec.battery.voltage_full_v if voltage_v is None else voltage_v
    n = int(round(len(levels) * hold_s * fs))
    t = np.arange(n) / fs
    step = np.minimum((t // hold_s).astype(int), len(levels) - 1)
    duty = np.zeros((n, vehicle.n_motors))
    gyro = rng.normal(0.0, noise, (n, 3))
    truth: list[dict] = [{} for _ in levels]
    for u in vehicle.units:
        labels = [u.name] if u.model.n_motors == 1 else [f"{u.name} upper", f"{u.name} lower"]
        extra = (offsets or {}).get(u.name, 0.0)
        for m, label in enumerate(labels):
            d_levels = [lv + extra + (lower_offset if m == 1 else 0.0) for lv in levels]
            duty[:, u.spec.motors[m]] = np.asarray(d_levels)[step]
            f_levels = []
            for i in range(len(levels)):
                duties = [levels[i] + extra + (lower_offset if mm == 1 else 0.0)
                          for mm in range(u.model.n_motors)]
                f = speed_factor * u.rotors.hz(duties, v)[m]
                f_levels.append(f)
                truth[i][label] = (f, 2 * f)
            f_t = np.asarray(f_levels)[step]
            phase = 2 * math.pi * np.cumsum(f_t) / fs
            for k, a in ((1, 0.02), (2, 0.01)):
                gyro += a * np.sin(k * phase[:, None] + rng.uniform(0, 2 * math.pi, 3))
    gyro += 0.03 * np.sin(2 * math.pi * resonance_hz * t[:, None] + np.array([0.0, 1.0, 2.0]))
    return Spoolup(t, gyro, duty, v, fs, list(levels), truth, resonance_hz)


def pwm(s: Spoolup, lo: float = 1000.0, hi: float = 2000.0) -> np.ndarray:
    return lo + s.duty * (hi - lo)


def write_csv(s: Spoolup, path: Path, every: int = 1) -> tuple[Path, str]:
    """The recording as a CSV (time in ms, gyro in deg/s, motors in PWM us, voltage in V);
    returns the path and its column mapping."""
    p = pwm(s)
    n_m = p.shape[1]
    head = ["Time (ms)", "gx (deg/s)", "gy (deg/s)", "gz (deg/s)"] + [
        f"M{i + 1} (us)" for i in range(n_m)] + ["Vbat"]
    lines = [",".join(head)]
    g = np.degrees(s.gyro)
    for i in range(0, s.time_s.size, every):
        row = [f"{1000 * s.time_s[i]:.3f}", *(f"{x:.6f}" for x in g[i]),
               *(f"{x:.1f}" for x in p[i]), f"{s.voltage_v:.2f}"]
        lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")
    mapping = ("time=Time (ms):ms,roll_rate=gx (deg/s):deg/s,pitch_rate=gy (deg/s):deg/s,"
               "yaw_rate=gz (deg/s):deg/s,voltage=Vbat:V,"
               + ",".join(f"motor_{i}=M{i + 1} (us):us" for i in range(n_m)))
    return path, mapping


# ------------------------------------------------------------------------------- ULog
def _ulog_message(kind: str, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), ord(kind)) + body


FIFO_FORMAT = ("sensor_gyro_fifo:uint64_t timestamp;uint64_t timestamp_sample;"
               "uint32_t device_id;float dt;float scale;uint8_t samples;"
               "int16_t[32] x;int16_t[32] y;int16_t[32] z;")
OUTPUTS_FORMAT = "actuator_outputs:uint64_t timestamp;uint32_t noutputs;float[16] output;"
BATTERY_FORMAT = "battery_status:uint64_t timestamp;float voltage_v;"


GYRO_FORMAT = "sensor_gyro:uint64_t timestamp;uint64_t timestamp_sample;float x;float y;float z;"
MOTORS_FORMAT = "actuator_motors:uint64_t timestamp;float[12] control;"


def write_ulog(s: Spoolup, path: Path, per_message: int = 4, scale: float = 1e-4,
               start_us: int = 1_000_000, with_gyro: bool = True,
               with_outputs: bool = True, gyro: str = "fifo", throttle: str = "outputs",
               params: dict[str, int] | None = None) -> Path:
    """The recording as a ULog: ``sensor_gyro_fifo`` (`per_message` samples a message,
    int16 at `scale` rad/s per count, ``timestamp_sample`` the last sample) or with `gyro`
    ``"sensor_gyro"`` one float sample a message; ``actuator_outputs`` (PWM us) or with
    `throttle` ``"motors"`` ``actuator_motors`` (the duty over `params`' PWM_MAIN_MIN/MAXn as
    a 0..1 command) at 100 Hz; ``battery_status`` at 10 Hz; `params` as int32 parameters."""
    out = [b"ULog" + bytes([1, 0x12, 0x35, 1]) + struct.pack("<Q", 0)]
    formats = [FIFO_FORMAT if gyro == "fifo" else GYRO_FORMAT,
               OUTPUTS_FORMAT if throttle == "outputs" else MOTORS_FORMAT, BATTERY_FORMAT]
    out += [_ulog_message("F", f.encode()) for f in formats]
    for name, value in (params or {}).items():
        key = f"int32_t {name}".encode()
        out.append(_ulog_message("P", bytes([len(key)]) + key + struct.pack("<i", value)))
    out += [_ulog_message("A", struct.pack("<BH", 0, i) + f.split(":")[0].encode())
            for i, f in enumerate(formats)]
    dt_us = 1e6 / s.fs
    events: list[tuple[int, bytes]] = []
    counts = np.clip(np.round(s.gyro / scale), -32767, 32767).astype(np.int16)
    if with_gyro and gyro == "sensor_gyro":
        for a in range(s.time_s.size):
            ts = start_us + int(round(a * dt_us))
            events.append((ts + 20, _ulog_message("D", struct.pack("<HQQfff", 0, ts + 20, ts,
                                                                   *s.gyro[a]))))
    elif with_gyro:
        for a in range(0, s.time_s.size - per_message + 1, per_message):
            last = start_us + int(round((a + per_message - 1) * dt_us))
            block = np.zeros((3, 32), dtype=np.int16)
            block[:, :per_message] = counts[a:a + per_message].T
            body = struct.pack("<HQQIffB", 0, last + 50, last, 1234, dt_us, scale, per_message)
            body += block.tobytes()
            events.append((last + 50, _ulog_message("D", body)))
    p = pwm(s)
    step = int(s.fs / 100)
    pp = params or {}
    for i in range(0, s.time_s.size, step) if with_outputs else ():
        ts = start_us + int(round(i * dt_us))
        if throttle == "outputs":
            row = np.zeros(16, dtype="<f4")
            row[:p.shape[1]] = p[i]
            events.append((ts, _ulog_message("D", struct.pack("<HQI", 1, ts, p.shape[1])
                                             + row.tobytes())))
        else:
            row = np.full(12, np.nan, dtype="<f4")
            for m in range(p.shape[1]):
                lo, hi = pp[f"PWM_MAIN_MIN{m + 1}"], pp[f"PWM_MAIN_MAX{m + 1}"]
                row[m] = (p[i, m] - lo) / (hi - lo)
            events.append((ts, _ulog_message("D", struct.pack("<HQ", 1, ts) + row.tobytes())))
    for i in range(0, s.time_s.size, int(s.fs / 10)):
        ts = start_us + int(round(i * dt_us))
        events.append((ts, _ulog_message("D", struct.pack("<HQf", 2, ts, s.voltage_v))))
    events.sort(key=lambda e: e[0])
    path.write_bytes(b"".join(out) + b"".join(e[1] for e in events))
    return path


# -------------------------------------------------------------------------- DataFlash
def _df_record(msg_id: int, fmt: str, *values) -> bytes:
    return bytes.fromhex("a395") + bytes([msg_id]) + struct.pack("<" + fmt, *values)


def _df_fmt(msg_id: int, name: bytes, fmt: str, columns: bytes) -> bytes:
    size = {"a": "64s", "N": "16s"}
    length = 3 + struct.calcsize("<" + "".join(size.get(c, c) for c in fmt))
    return _df_record(128, "BB4s16s64s", msg_id, length, name, fmt.encode(), columns)


def write_dataflash(s: Spoolup, path: Path, batch: int = 1024, mul: float = 938.0,
                    start_us: int = 5_000_000, per_level: int = 4, gyro: str = "isb",
                    ctun: bool = False, params: dict[str, float] | None = None,
                    wrap: int = 65536) -> Path:
    """The recording as an ArduPilot batch-sampler log: `per_level` gyro batches of `batch`
    samples (``ISBH`` type 1, ``ISBD`` of 32 samples, ``x * mul`` counts, one after the other
    as the sampler's gaps between them) inside every level, its throttle in
    ``RCOU`` (PWM us) at 50 Hz and ``BAT`` at 10 Hz. With `gyro` ``"gyr"`` (``"imu"``) every
    sample is a ``GYR`` (``IMU``) record instead; with `ctun` the throttle is ``CTUN.ThO``
    (the mean duty, as ArduPilot's thrust with MOT_THST_EXPO 0 and MOT_SPIN 0..1) and no
    ``RCOU``; `params` are ``PARM`` records; batch numbers ``N`` count modulo `wrap`."""
    parts = [_df_fmt(64, b"ISBH", "QHBBHHQf", b"TimeUS,N,type,instance,mul,smp_cnt,SampleUS,"
                     b"smp_rate"),
             _df_fmt(65, b"ISBD", "QHHaaa", b"TimeUS,N,seqno,x,y,z"),
             _df_fmt(66, b"RCOU", "QHHHHHHHH", b"TimeUS,C1,C2,C3,C4,C5,C6,C7,C8"),
             _df_fmt(67, b"BAT", "QBf", b"TimeUS,Inst,Volt"),
             _df_fmt(68, b"GYR", "QBQfff", b"TimeUS,I,SampleUS,GyrX,GyrY,GyrZ"),
             _df_fmt(69, b"IMU", "QBfff", b"TimeUS,I,GyrX,GyrY,GyrZ"),
             _df_fmt(70, b"CTUN", "Qf", b"TimeUS,ThO"),
             _df_fmt(71, b"PARM", "QNf", b"TimeUS,Name,Value")]
    parts += [_df_record(71, "Q16sf", 0, k.encode(), v) for k, v in (params or {}).items()]
    dt_us = 1e6 / s.fs
    events: list[tuple[int, bytes]] = []
    p = np.round(pwm(s)).astype(int)
    for i in range(0, s.time_s.size, int(s.fs / 50)):
        ts = start_us + int(round(i * dt_us))
        if ctun:
            events.append((ts, _df_record(70, "Qf", ts, float(s.duty[i].mean()))))
            continue
        ch = [int(x) for x in p[i][:8]] + [0] * (8 - min(8, p.shape[1]))
        events.append((ts, _df_record(66, "QHHHHHHHH", ts, *ch)))
    for i in range(0, s.time_s.size, int(s.fs / 10)):
        ts = start_us + int(round(i * dt_us))
        events.append((ts, _df_record(67, "QBf", ts, 0, s.voltage_v)))
    if gyro in ("gyr", "imu"):
        for a in range(s.time_s.size):
            ts = start_us + int(round(a * dt_us))
            if gyro == "gyr":
                events.append((ts + 30, _df_record(68, "QBQfff", ts + 30, 0, ts, *s.gyro[a])))
            else:
                events.append((ts, _df_record(69, "QBfff", ts, 0, *s.gyro[a])))
        events.sort(key=lambda e: e[0])
        path.write_bytes(b"".join(parts) + b"".join(e[1] for e in events))
        return path
    hold = s.time_s.size // len(s.levels)
    counts = np.clip(np.round(s.gyro * mul), -32767, 32767).astype("<i2")
    starts = [level * hold + (hold - per_level * batch) // 2 + j * batch  # inside the level
              for level in range(len(s.levels)) for j in range(per_level)]
    for i, a in enumerate(starts):
        n = i % wrap
        t0 = start_us + int(round(a * dt_us))
        te = start_us + int(round((a + batch) * dt_us))
        events.append((te, _df_record(64, "QHBBHHQf", te, n, 1, 0, int(mul), batch, t0,
                                      s.fs)))
        for k in range(batch // 32):
            c = counts[a + 32 * k:a + 32 * (k + 1)]
            events.append((te + 1 + k, _df_record(65, "QHH64s64s64s", te + 1 + k, n, k,
                                                  c[:, 0].tobytes(), c[:, 1].tobytes(),
                                                  c[:, 2].tobytes())))
    events.sort(key=lambda e: e[0])
    path.write_bytes(b"".join(parts) + b"".join(e[1] for e in events))
    return path
