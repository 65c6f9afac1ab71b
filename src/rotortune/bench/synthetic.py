"""Seeded synthetic bench data from a physical motor-propeller model.

Used for the bundled reference vehicles and for tests that need a known truth. The model: an
ESC with a dead zone scales the battery voltage; a DC motor (Kv, winding resistance, no-load
current) drives a propeller whose thrust and torque grow with rotor speed squared; the
battery sags with its internal resistance; the load cell adds Gaussian noise. In a coaxial
pair the lower rotor loses about 20 % of its thrust in the upper rotor's wake.

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> from rotortune.bench.data import load_bench
>>> motor = MotorPropeller(kv_rpm_per_v=400, resistance_ohm=0.1, no_load_current_a=0.8,
...                        thrust_coeff=2e-5, torque_coeff=3e-7)
>>> round(float(motor.speed(1.0, 25.2)), 1), float(motor.speed(0.04, 25.2))  # dead zone
(999.6, 0.0)
>>> rec = step_test([motor], 25.2, seed=1)
>>> rec["duty"].shape, round(float(rec["truth_thrust_n"][-1]), 2)
((21, 1), 19.59)
>>> with tempfile.TemporaryDirectory() as tmp:
...     data = load_bench(write_tyto_csv(Path(tmp) / "single_25.2v.csv", rec))
>>> data.kind, len(data), round(float(data.thrust_n.max()), 2)
('single', 21, 19.58)
>>> wake_factor(np.array([0.0, 500.0]), np.array([500.0, 500.0]))
array([1. , 0.8])
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import cast

import numpy as np

from rotortune.core.files import atomic_path


@dataclass(frozen=True)
class MotorPropeller:
    """One motor with its propeller.

    Attributes
    ----------
    kv_rpm_per_v : float
        Motor velocity constant.
    resistance_ohm : float
        Winding (plus ESC) resistance.
    no_load_current_a : float
        Current that turns the unloaded motor (friction, iron losses).
    thrust_coeff : float
        Thrust per rotor speed squared, N/(rad/s)².
    torque_coeff : float
        Propeller torque per rotor speed squared, N·m/(rad/s)².
    dead_zone : float
        Duty below which the ESC does not spin the motor.
    """

    kv_rpm_per_v: float
    resistance_ohm: float
    no_load_current_a: float
    thrust_coeff: float
    torque_coeff: float
    dead_zone: float = 0.05

    def speed(self, duty, voltage_v) -> np.ndarray:
        """Steady rotor speed (rad/s) at a duty and ESC supply voltage."""
        duty = np.asarray(duty, dtype=float)
        kv = self.kv_rpm_per_v * 2 * math.pi / 60
        v_eff = np.asarray(voltage_v) * np.clip((duty - self.dead_zone) / (1 - self.dead_zone),
                                                0.0, 1.0)
        # V_eff = R (I0 + cQ Kv w²) + w / Kv, solved for w >= 0
        a = self.resistance_ohm * self.torque_coeff * kv
        b = 1.0 / kv
        c = self.resistance_ohm * self.no_load_current_a - v_eff
        w = (-b + np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))) / (2 * a)
        return np.where(c < 0, w, 0.0)

    def supply_current(self, duty, voltage_v) -> np.ndarray:
        """Current drawn from the supply (A): motor current scaled by the ESC's duty."""
        w = self.speed(duty, voltage_v)
        kv = self.kv_rpm_per_v * 2 * math.pi / 60
        motor = np.where(w > 0, self.no_load_current_a + self.torque_coeff * w * w * kv, 0.0)
        d_eff = np.clip((np.asarray(duty) - self.dead_zone) / (1 - self.dead_zone), 0.0, 1.0)
        return motor * d_eff

    def scaled_to(self, max_thrust_n: float, voltage_v: float) -> MotorPropeller:
        """The same motor with thrust and torque coefficients scaled (their ratio kept) so that
        full duty at `voltage_v` gives `max_thrust_n`."""
        lo, hi = 1e-3, 1e3
        for _ in range(100):
            k = math.sqrt(lo * hi)
            mp = replace(self, thrust_coeff=self.thrust_coeff * k,
                         torque_coeff=self.torque_coeff * k)
            t = float(mp.thrust_coeff * mp.speed(1.0, voltage_v) ** 2)
            lo, hi = (k, hi) if t < max_thrust_n else (lo, k)
        return mp


@dataclass(frozen=True)
class BenchTruth:
    """Noise-free outputs of a (single or coaxial) unit at given inputs."""

    thrust_n: np.ndarray
    torque_nm: np.ndarray
    current_a: np.ndarray
    rpm: np.ndarray


def wake_factor(w_upper: np.ndarray, w_lower: np.ndarray) -> np.ndarray:
    """Share of its free thrust the lower rotor keeps in the upper rotor's wake.

    0.8 when both turn alike (the 20 % coaxial loss), 1 with the upper rotor stopped.
    """
    wu2, wl2 = w_upper ** 2, w_lower ** 2
    share = np.where(wu2 + wl2 > 0, 2 * wu2 / np.maximum(wu2 + wl2, 1e-12), 0.0)
    return 1.0 - 0.2 * np.minimum(share, 1.0)


def unit_truth(motors: Sequence[MotorPropeller], duty, voltage_v) -> BenchTruth:
    """Thrust, torque, supply current and rpm of a unit at `duty` (n, 1 or 2) and voltage.

    Coaxial torque is the net reaction torque, positive when it opposes the upper rotor.
    """
    duty = np.atleast_2d(np.asarray(duty, dtype=float))
    if duty.shape[0] == 1 and duty.shape[1] > len(motors):
        duty = duty.T
    v = np.broadcast_to(np.asarray(voltage_v, dtype=float), duty.shape[:1])
    w = [m.speed(duty[:, i], v) for i, m in enumerate(motors)]
    # one or two motors: the sum is an array, never the empty sum's 0
    current = cast(np.ndarray,
                   sum(m.supply_current(duty[:, i], v) for i, m in enumerate(motors)))
    if len(motors) == 1:
        m = motors[0]
        thrust, torque = m.thrust_coeff * w[0] ** 2, m.torque_coeff * w[0] ** 2
    else:
        up, lo = motors
        thrust = up.thrust_coeff * w[0] ** 2 + lo.thrust_coeff * w[1] ** 2 * wake_factor(*w)
        torque = up.torque_coeff * w[0] ** 2 - lo.torque_coeff * w[1] ** 2
    rpm = w[0] * 60 / (2 * math.pi)
    return BenchTruth(thrust, torque, current, rpm)


@dataclass(frozen=True)
class Noise:
    """Load-cell and sensor noise standard deviations of a synthetic bench."""

    thrust_n: float = 0.02
    torque_nm: float = 0.002
    current_a: float = 0.02
    voltage_v: float = 0.005


def step_test(
    motors: Sequence[MotorPropeller],
    battery_v: float,
    *,
    duties: np.ndarray | None = None,
    internal_resistance_ohm: float = 0.02,
    noise: Noise = Noise(),
    seed: int = 0,
    step_s: float = 2.0,
) -> dict[str, np.ndarray]:
    """A bench step test: one steady sample per duty step.

    Parameters
    ----------
    motors : one MotorPropeller (single unit) or two (coaxial: upper, lower)
    battery_v : float
        Open-circuit battery voltage; the measured voltage sags with the current drawn.
    duties : ndarray (n, len(motors)), optional
        The duty steps; default 21 steps 0..1 (single) or a 9 x 9 grid (coaxial).

    Returns
    -------
    dict of str -> ndarray
        ``time_s, duty (n, k), voltage_v, thrust_n, torque_nm, current_a, rpm`` (measured,
        noisy) and ``truth_*`` (noise-free, at the measured voltage).
    """
    k = len(motors)
    if duties is None:
        g = np.linspace(0.0, 1.0, 21 if k == 1 else 9)
        duties = g[:, None] if k == 1 else np.array([(a, b) for a in g for b in g])
    duties = np.asarray(duties, dtype=float).reshape(-1, k)
    # Measured voltage V = V_batt - R_batt * I(V): a fixed point, contracting for small R.
    v = np.full(len(duties), float(battery_v))
    for _ in range(50):
        v = battery_v - internal_resistance_ohm * unit_truth(motors, duties, v).current_a
    truth = unit_truth(motors, duties, v)
    rng = np.random.default_rng(seed)
    n = len(duties)
    return {
        "time_s": np.arange(n) * step_s,
        "duty": duties,
        "voltage_v": v + rng.normal(0, noise.voltage_v, n),
        "thrust_n": truth.thrust_n + rng.normal(0, noise.thrust_n, n),
        "torque_nm": truth.torque_nm + rng.normal(0, noise.torque_nm, n),
        "current_a": truth.current_a + rng.normal(0, noise.current_a, n),
        "rpm": np.round(truth.rpm),
        "truth_voltage_v": v,
        "truth_thrust_n": truth.thrust_n,
        "truth_torque_nm": truth.torque_nm,
        "truth_current_a": truth.current_a,
    }


def vibration_test(
    levels: Sequence[float] = (0.0, 0.3, 0.5, 0.7, 0.9),
    *,
    rate_hz: float = 500.0,
    seconds_per_level: float = 4.0,
    acc_sd_g: tuple[float, float] = (0.01, 0.25),
    gyro_sd_deg_s: tuple[float, float] = (0.1, 2.5),
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """IMU vibration recording over constant throttle levels, standard deviations growing
    linearly with duty from the first to the second value of each pair."""
    rng = np.random.default_rng(seed)
    per = int(rate_hz * seconds_per_level)
    duty = np.repeat(np.asarray(levels, float), per)
    n = len(duty)
    acc_sd = acc_sd_g[0] + (acc_sd_g[1] - acc_sd_g[0]) * duty
    gyro_sd = gyro_sd_deg_s[0] + (gyro_sd_deg_s[1] - gyro_sd_deg_s[0]) * duty
    out = {"time_s": np.arange(n) / rate_hz, "duty": duty[:, None]}
    for axis, mean in (("x", 0.0), ("y", 0.0), ("z", -1.0)):
        out[f"acc_{axis}_g"] = mean + 0.02 * duty + rng.normal(0, 1, n) * acc_sd
        out[f"gyro_{axis}_deg_s"] = rng.normal(0, 1, n) * gyro_sd
    out["vibration_g"] = np.sqrt(3) * acc_sd
    return out


def lag_test(motor: MotorPropeller, battery_v: float, *, rise_s: float, fall_s: float,
             steps=(0.2, 0.7, 0.3, 0.8, 0.2), step_s: float = 1.0, rate_hz: float = 200.0,
             rpm_sd: float = 20.0, seed: int = 0) -> dict[str, np.ndarray]:
    """ESC step test sampled at `rate_hz`: rotor speed follows each duty step as a first-order
    lag with `rise_s` going up and `fall_s` going down."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    per = int(round(step_s * rate_hz))
    duty = np.repeat(np.asarray(steps, float), per)
    target = motor.speed(duty, battery_v) * 60 / (2 * math.pi)
    rpm = np.empty_like(target)
    y = target[0]
    for i, goal in enumerate(target):
        tau = rise_s if goal > y else fall_s
        y = goal + (y - goal) * math.exp(-dt / tau)
        rpm[i] = y
    return {"time_s": np.arange(len(duty)) * dt, "duty": duty[:, None],
            "rpm": rpm + rng.normal(0, rpm_sd, len(rpm)),
            "thrust_n": motor.thrust_coeff * (rpm * 2 * math.pi / 60) ** 2}


def write_tyto_csv(path: str | Path, record: dict[str, np.ndarray], *,
                   pwm_us: tuple[float, float] = (1000.0, 2000.0),
                   thrust_unit: str = "N") -> Path:
    """Write a synthetic record as a Tyto/RCbenchmark-style CSV (atomically)."""
    factor = {"N": 1.0, "kgf": 1 / 9.80665, "gf": 1000 / 9.80665}[thrust_unit]
    duty = record["duty"]
    us = pwm_us[0] + duty * (pwm_us[1] - pwm_us[0])
    cols: list[tuple[str, np.ndarray, str]] = [("Time (s)", record["time_s"], "{:.4f}")]
    if duty.shape[1] == 1:
        cols.append(("ESC signal (µs)", us[:, 0], "{:.0f}"))
    else:
        cols += [("ESC signal 1 (µs)", us[:, 0], "{:.0f}"),
                 ("ESC signal 2 (µs)", us[:, 1], "{:.0f}")]
    for key, header in (("acc_x_g", "AccX (g)"), ("acc_y_g", "AccY (g)"), ("acc_z_g", "AccZ (g)"),
                        ("gyro_x_deg_s", "GyroX (deg/s)"), ("gyro_y_deg_s", "GyroY (deg/s)"),
                        ("gyro_z_deg_s", "GyroZ (deg/s)"), ("torque_nm", "Torque (N·m)")):
        if key in record:
            cols.append((header, record[key], "{:.6f}"))
    if "thrust_n" in record:
        cols.append((f"Thrust ({thrust_unit})", record["thrust_n"] * factor, "{:.6f}"))
    for key, header, fmt in (("voltage_v", "Voltage (V)", "{:.4f}"),
                             ("current_a", "Current (A)", "{:.4f}"),
                             ("rpm", "Motor Electrical Speed (RPM)", "{:.0f}"),
                             ("vibration_g", "Vibration (g)", "{:.5f}")):
        if key in record:
            cols.append((header, record[key], fmt))
    lines = [",".join(h for h, _, _ in cols) + ",App message,"]
    for i in range(len(duty)):
        lines.append(",".join(fmt.format(v[i]) for _, v, fmt in cols) + ",,")
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return Path(path)
