"""Tests of rotortune.bench.noise against seeded Gaussian noise of known deviation.

Every log has a throttle-dependent mean and a slow drift that must not count as noise.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from scipy.signal import lfilter

from rotortune.bench.noise import estimate_noise, write_noise_yaml
from rotortune.bench.table import ColumnMap, read_bench_file
from rotortune.core.errors import InputError

G = 9.80665
FS = 100.0  # Hz
N = 2500  # samples per segment
TYTO_HEADER = ("Time (s),ESC signal (µs),AccX (g),AccY (g),AccZ (g),Vibration (g),Thrust (N),"
               "Voltage (V),Current (A)")
# ESC levels of the segments in order (1300 comes twice) and the acc_x deviation at each, g.
LEVELS = [1000.0, 1300.0, 1500.0, 1700.0, 1300.0]
SIGMA_X = {1000.0: 0.005, 1300.0: 0.02, 1500.0: 0.04, 1700.0: 0.07}
AXIS_SCALE = {"acc_x_m_s2": 1.0, "acc_y_m_s2": 0.8, "acc_z_m_s2": 1.5}
VIB_G = {1000.0: 0.01, 1300.0: 0.05, 1500.0: 0.1, 1700.0: 0.2}


def rel_tol(samples: int) -> float:
    """Five standard errors of a sample standard deviation, relative."""
    return 5.0 / math.sqrt(2.0 * samples)


def write_csv(path, header: str, columns: list[np.ndarray]) -> None:
    rows = [",".join(repr(float(v)) for v in row) for row in np.column_stack(columns)]
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")


def tyto_log(tmp_path, seed: int = 1):
    """A Tyto CSV with known acc deviation per level; returns its path."""
    rng = np.random.default_rng(seed)
    esc = np.repeat(LEVELS, N)
    t = np.arange(len(esc)) / FS
    drift = np.tile(np.linspace(-0.02, 0.02, N), len(LEVELS))  # g, slow, per segment
    offset = (esc - 1000.0) / 700.0 * 0.5  # g, the throttle's effect on the mean
    sigma = np.array([SIGMA_X[e] for e in esc])
    acc = [offset * s + drift + k * sigma * rng.standard_normal(len(esc))
           for s, k in zip((1.0, -1.0, 0.3), AXIS_SCALE.values())]
    acc[2] += -1.0
    vib = np.array([VIB_G[e] for e in esc]) + 0.002 * rng.standard_normal(len(esc))
    thrust = (esc - 1000.0) * 0.02
    volt = np.full(len(esc), 16.0)
    path = tmp_path / "stand.csv"
    write_csv(path, TYTO_HEADER, [t, esc, *acc, vib, thrust, volt, thrust * 2.0])
    return path


def test_tyto_acc_std_per_level_recovered_and_mean_offset_not_counted(tmp_path):
    est = estimate_noise(read_bench_file(tyto_log(tmp_path)), settle_s=0.255)
    assert [lv.signal for lv in est.by_throttle] == [{"esc_us": e} for e in sorted(SIGMA_X)]
    # 0.255 s at 100 Hz drops 26 samples after every change; the first segment keeps all
    assert [lv.samples for lv in est.by_throttle] == [N, 2 * (N - 26), N - 26, N - 26]
    for lv in est.by_throttle:
        e = lv.signal["esc_us"]
        for ch, k in AXIS_SCALE.items():
            want = k * SIGMA_X[e] * G
            assert lv.std[ch] == pytest.approx(want, rel=rel_tol(lv.samples)), (e, ch)
        assert lv.std["vibration_m_s2"] == pytest.approx(VIB_G[e] * G, rel=0.01)
    # pooled: variances weighted by samples
    n = np.array([lv.samples for lv in est.by_throttle])
    pooled = math.sqrt(np.sum(n * np.array([SIGMA_X[e] for e in sorted(SIGMA_X)]) ** 2) / n.sum())
    assert est.std["acc_x_m_s2"] == pytest.approx(pooled * G, rel=rel_tol(int(n.sum())))
    assert est.samples == n.sum()
    assert any("vibration" in note and "as is" in note for note in est.notes)


def test_sensor_noise_from_accelerometer_at_highest_throttle(tmp_path):
    est = estimate_noise(read_bench_file(tyto_log(tmp_path, seed=2)))
    raw = est.sensor_noise(accel_weight=1.0)
    assert set(raw) == {"attitude_rad"}  # no gyro, no barometer on a bench
    worst = max(AXIS_SCALE.values()) * SIGMA_X[1700.0]  # g: z axis at 1700 us
    assert raw["attitude_rad"] == pytest.approx(math.atan(worst), rel=rel_tol(N - 30))
    # the attenuation matches a complementary filter run on white tilt noise
    noise = np.random.default_rng(3).standard_normal(1_000_000)
    for a in (0.02, 0.2):
        theta = lfilter([a], [1.0, -(1.0 - a)], noise)
        ratio = est.sensor_noise(accel_weight=a)["attitude_rad"] / raw["attitude_rad"]
        assert ratio == pytest.approx(np.std(theta), rel=0.03)
    assert est.sensor_noise() == est.sensor_noise(accel_weight=0.02)
    with pytest.raises(InputError, match="accel_weight"):
        est.sensor_noise(accel_weight=0.0)


def gyro_log(tmp_path, levels, sigma_dps, seed=4):
    """A generic table with gyro columns in deg/s; returns the table read through a mapping."""
    rng = np.random.default_rng(seed)
    esc = np.repeat(levels, N)
    t = np.arange(len(esc)) / FS
    sig = np.array([sigma_dps[e] for e in esc])  # (n, 3)
    bias = (esc[:, None] - 1000.0) / 100.0 * np.array([1.0, -2.0, 0.5])  # deg/s
    gyro = bias + sig * rng.standard_normal(sig.shape)
    path = tmp_path / "imu.csv"
    write_csv(path, "t,pwm,F,gx,gy,gz", [t, esc, (esc - 1000.0) * 0.01, *gyro.T])
    cols = ColumnMap.parse("time=t:s,esc=pwm:us,thrust=F:N,gyro_x=gx:deg/s,gyro_y=gy:deg/s,"
                           "gyro_z=gz:deg/s")
    return read_bench_file(path, cols)


SIGMA_DPS = {1100.0: (0.1, 0.1, 0.05), 1400.0: (0.5, 0.4, 0.2), 1800.0: (1.2, 1.5, 0.6)}


def test_mapped_gyro_std_in_rad_s_per_level(tmp_path):
    est = estimate_noise(gyro_log(tmp_path, list(SIGMA_DPS), SIGMA_DPS))
    assert len(est.by_throttle) == 3
    for lv in est.by_throttle:
        for ch, s in zip(("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s"),
                         SIGMA_DPS[lv.signal["esc_us"]]):
            assert lv.std[ch] == pytest.approx(math.radians(s), rel=rel_tol(lv.samples))
    out = est.sensor_noise()
    assert set(out) == {"rate_rad_s"}  # no accelerometer: no attitude noise
    assert out["rate_rad_s"] == pytest.approx(math.radians(1.5), rel=rel_tol(N - 30))
    assert not any("vibration" in note for note in est.notes)


def test_one_level_has_no_breakdown(tmp_path):
    est = estimate_noise(gyro_log(tmp_path, [1500.0], {1500.0: (0.3, 0.6, 0.9)}))
    assert est.by_throttle == ()
    assert est.std["gyro_z_rad_s"] == pytest.approx(math.radians(0.9), rel=rel_tol(N))
    assert est.sensor_noise()["rate_rad_s"] == est.std["gyro_z_rad_s"]
    assert any("no per-throttle breakdown" in note for note in est.notes)


def test_yaml_round_trip(tmp_path):
    est = estimate_noise(read_bench_file(tyto_log(tmp_path)))
    out = write_noise_yaml(est, tmp_path / "out" / "noise.yaml", accel_weight=0.05)
    doc = yaml.safe_load(out.read_text(encoding="utf-8"))
    assert doc["sensors"] == {"noise": est.sensor_noise(accel_weight=0.05)}
    assert doc["noise_overall"] == {"samples": est.samples, "std": est.std}
    assert doc["noise_by_throttle"] == [
        {**lv.signal, "samples": lv.samples, "std": lv.std} for lv in est.by_throttle]
    assert doc["notes"] == list(est.notes)
    assert doc["source"] == est.source
    assert sorted(p.name for p in out.parent.iterdir()) == ["noise.yaml"]  # no temp file left


def test_no_imu_columns_names_the_file(tmp_path):
    path = tmp_path / "plain.csv"
    write_csv(path, "Time (s),ESC signal (µs),Thrust (N)",
              [np.arange(100) / FS, np.full(100, 1500.0), np.ones(100)])
    with pytest.raises(InputError, match="no IMU columns") as err:
        estimate_noise(read_bench_file(path))
    assert err.value.file == str(path)


def test_too_few_samples(tmp_path):
    path = tmp_path / "short.csv"
    n = 10
    write_csv(path, TYTO_HEADER, [np.arange(n) / FS, np.full(n, 1500.0), *np.ones((7, n))])
    with pytest.raises(InputError, match="10 samples") as err:
        estimate_noise(read_bench_file(path))
    assert err.value.file == str(path)


def test_ramp_has_no_constant_segment(tmp_path):
    path = tmp_path / "ramp.csv"
    n = 500
    write_csv(path, TYTO_HEADER, [np.arange(n) / FS, np.linspace(1000.0, 2000.0, n),
                                  *np.random.default_rng(0).standard_normal((7, n))])
    with pytest.raises(InputError, match="no segment of constant signal") as err:
        estimate_noise(read_bench_file(path))
    assert err.value.file == str(path)
