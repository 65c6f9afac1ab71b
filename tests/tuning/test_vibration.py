"""The vibration spectrum against throttle: peaks of a synthetic spool-up with known rotor
frequencies found within the PSD's resolution and matched to the right rotor and harmonic,
a resonance no rotor makes reported unmatched, rotors faster than predicted not matched,
the bin PSD against scipy.signal.welch, noise alone giving no peak, the throttle conversions
against hand-computed duties, the figure, the Section and the CLI."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch
from typer.testing import CliRunner

from rotortune.airframe.vehicle import load_vehicle
from rotortune.cli import app
from rotortune.logs.vibration import Throttle, VibrationLog, blocks_from_samples
from rotortune.report.vibration_summary import vibration_section
from rotortune.tuning.vibration import (
    MATCH_SHARE,
    analyse_vibration,
    log_duties,
    rotor_hz,
    vibration_analysis,
)
from spoolup import spoolup, write_csv, write_dataflash, write_ulog

runner = CliRunner()


@pytest.fixture(scope="module")
def falcon():
    return load_vehicle("falcon-v5")


@pytest.fixture(scope="module")
def stair(falcon):
    return spoolup(falcon)


def _bin_of(result: dict, level: float) -> dict:
    return next(b for b in result["bins"] if b["throttle_low"] <= level < b["throttle_high"])


def _check_found(result: dict, s) -> None:
    """Every true fundamental and blade pass is a matched peak within the resolution, named
    for a rotor turning at it; the resonance is unmatched."""
    df = result["resolution_hz"]
    assert df == pytest.approx(s.fs / 1024)
    for level, truth in zip(s.levels, s.truth):
        b = _bin_of(result, level)
        for k, harmonic in ((0, "fundamental"), (1, "blade pass")):
            hz = {f[k] for f in truth.values()}
            for f in hz:
                near = [p for p in b["matched"] if abs(p["hz"] - f) <= df]
                assert near, (level, harmonic, f, b["matched"], b["unmatched"])
                p = near[0]
                assert p["harmonic"] == harmonic and abs(truth[p["rotor"]][k] - f) <= df
                assert abs(p["predicted_hz"] - f) <= df
        assert [p["hz"] for p in b["unmatched"]] == [pytest.approx(s.resonance_hz, abs=df)]


def test_csv_spoolup_peaks_are_the_rotors(tmp_path, falcon, stair):
    path, cols = write_csv(stair, tmp_path / "spool.csv")
    r = vibration_analysis(falcon, path, cols)
    assert len(r["bins"]) == len(stair.levels)
    _check_found(r, stair)
    json.dumps(r, allow_nan=False)


def test_ulog_fifo_spoolup(tmp_path, falcon, stair):
    r = vibration_analysis(falcon, write_ulog(stair, tmp_path / "spool.ulg"))
    assert r["gyro"] == "sensor_gyro_fifo" and r["throttle"] == "actuator_outputs"
    _check_found(r, stair)
    # hover (0.626 duty at 16.8 V) falls in the 0.60-0.65 bin: the 0.625 level's rotors
    h = r["hover"]
    b = r["bins"][h["bin"]]
    assert b["throttle_low"] <= h["throttle"] < b["throttle_high"] and h["can_hover"]
    truth = stair.truth[stair.levels.index(0.625)]["front-right upper"]
    assert h["fundamental_hz"] == [pytest.approx(truth[0], abs=r["resolution_hz"])]
    assert h["blade_pass_hz"] == [pytest.approx(truth[1], abs=r["resolution_hz"])]
    for p in b["peaks"]:  # the axes' levels add up to the peak's
        total = 10 * np.log10(sum(10 ** (x / 10) for x in p["axes_db"]))
        assert total == pytest.approx(p["level_db"], abs=0.15)


def test_batch_sampler_spoolup(tmp_path, falcon, stair):
    r = vibration_analysis(falcon, write_dataflash(stair, tmp_path / "spool.bin"))
    assert r["gyro"] == "ISBH/ISBD" and [b["segments"] for b in r["bins"]] == [4] * 5
    _check_found(r, stair)


def test_rotors_faster_than_predicted_stay_unmatched(tmp_path, falcon):
    """Rotors 15 % faster than the speed curve says: the peaks are found where they are and
    reported unmatched (beyond the 5 % + 2 bins the match allows)."""
    s = spoolup(falcon, levels=(0.525, 0.725), speed_factor=1.15)
    r = vibration_analysis(falcon, write_ulog(s, tmp_path / "fast.ulg"))
    df = r["resolution_hz"]
    for level, truth in zip(s.levels, s.truth):
        b = _bin_of(r, level)
        f1, f2 = truth["front-right upper"]
        assert 0.15 / 1.15 * f1 > MATCH_SHARE * f1 + 2 * df  # the test means what it says
        assert b["matched"] == []
        found = [p["hz"] for p in b["unmatched"]]
        for f in (f1, f2, s.resonance_hz):
            assert any(abs(x - f) <= df for x in found), (f, found)


def test_coaxial_lower_at_another_duty_is_its_own_peak(tmp_path, falcon):
    """The lower motors run 0.1 duty above the upper ones: two fundamentals, each matched to
    the rotors that turn at it (outputs 0-3 upper, 4-7 lower on falcon-v5)."""
    s = spoolup(falcon, levels=(0.45,), hold_s=6.0, lower_offset=0.1)
    r = vibration_analysis(falcon, write_ulog(s, tmp_path / "coax.ulg"))
    b = r["bins"][0]
    up, low = s.truth[0]["front-right upper"][0], s.truth[0]["front-right lower"][0]
    assert abs(up - low) > 10
    fund = {round(p["hz"]): p["rotor"].split()[-1] for p in b["matched"]
            if p["harmonic"] == "fundamental"}
    assert len(fund) == 2
    assert r["hover"]["bin"] is None and any("no throttle bin at the hover" in n
                                             for n in r["notes"])
    for hz, which in fund.items():
        assert which == ("upper" if abs(hz - up) < abs(hz - low) else "lower")
        assert min(abs(hz - up), abs(hz - low)) <= r["resolution_hz"]


def _log(t, xyz, duty, n_motors=8, volts=16.8) -> VibrationLog:
    th = Throttle(t[::10], np.repeat(np.asarray(duty)[::10, None], n_motors, axis=1), "duty",
                  "test", tuple(range(n_motors)))
    return VibrationLog(Path("test.csv"), "csv", "table", tuple(blocks_from_samples(t, xyz)),
                        th, (t[::10], np.full(t[::10].size, volts)))


def test_bin_psd_is_welch(falcon):
    """One block at one throttle: the bin's PSD is scipy.signal.welch of the block."""
    fs, n = 1000.0, 5000
    rng = np.random.default_rng(3)
    t = np.arange(n) / fs
    xyz = rng.normal(0, 0.01, (n, 3)) + 0.02 * np.sin(2 * np.pi * 77 * t)[:, None]
    res = analyse_vibration(falcon, _log(t, xyz, np.full(n, 0.5)), nperseg=512)
    assert len(res.bins) == 1
    f, pxx = welch(xyz.T, fs=fs, window="hann", nperseg=512, noverlap=256)
    np.testing.assert_allclose(res.frequency_hz, f)
    np.testing.assert_allclose(res.bins[0]["psd"], pxx.T[:, :], rtol=1e-10, atol=0)


@pytest.mark.parametrize("seed", range(10))
def test_noise_alone_has_no_peak(falcon, seed):
    """White noise averaged over the fewest segments a bin takes (3): no peak passes."""
    fs, n = 2000.0, 2048
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    res = analyse_vibration(falcon, _log(t, rng.normal(0, 0.01, (n, 3)), np.full(n, 0.5)),
                            nperseg=1024)
    assert res.bins[0]["segments"] == 3 and res.bins[0]["peaks"] == []


def test_too_short_or_mixed_rates_are_refused(falcon):
    """Short blocks at 2 kHz (most samples) set the rate; the one long block is at 1 kHz: none at
    the rate holds a segment."""
    from rotortune.core.errors import InputError
    from rotortune.logs.vibration import GyroBlock

    t = np.arange(0, 45.0, 0.01)  # the throttle
    base = _log(t, np.zeros((t.size, 3)), np.full(t.size, 0.5))
    blocks = tuple(GyroBlock(float(k), 2000.0, np.zeros((100, 3))) for k in range(40)) + (
        GyroBlock(41.0, 1000.0, np.zeros((3000, 3))),)
    log = VibrationLog(base.source, "csv", "table", blocks, base.throttle)
    assert log.rate_hz == 2000.0
    with pytest.raises(InputError, match="no gyro block at the recording's rate"):
        analyse_vibration(falcon, log, nperseg=1024)


def test_rotor_hz_is_the_airframe_speed_curve(falcon):
    u = falcon.units[0]
    for d, v in ((0.3, 16.8), (0.55, 14.0), (0.9, 15.5)):
        got = rotor_hz(u, 1, np.array([d, d]), np.array([v, v]))
        assert got == pytest.approx([u.rotors.hz([d, d], v)[1]] * 2, rel=1e-12)


def _with_throttle(vehicle, th: Throttle, fmt: str, params: dict) -> VibrationLog:
    t = np.arange(256) / 1000.0
    return VibrationLog(Path("x"), fmt, "test", tuple(blocks_from_samples(t, np.zeros((256, 3)))),
                        th, None, params)


def test_throttle_to_duty_by_hand(falcon):
    t = np.array([0.0, 1.0])
    # PX4 commands over PWM_MAIN_MIN1/MAX1 = 1100/1900 us, a 1000-2000 us ESC range
    th = Throttle(t, np.array([[0.0, 0.5], [1.0, np.nan]]), "command", "actuator_motors", (0, 1))
    _, duty, notes = log_duties(falcon, _with_throttle(
        falcon, th, "ulog", {"PWM_MAIN_MIN1": 1100.0, "PWM_MAIN_MAX1": 1900.0}))
    assert duty[:, 0] == pytest.approx([0.1, 0.9])
    idle = falcon.idle_duty[1]  # output 2 has no parameters: the vehicle's idle to full
    assert duty[:, 1] == pytest.approx([idle + 0.5 * (1 - idle), 0.0])  # NaN: disarmed
    assert any("outputs 2" in n for n in notes) and any("not in the log" in n for n in notes)
    # outputs that are no pulse widths (DShot values 0-1999) are said
    th = Throttle(t, np.array([[300.0], [1500.0]]), "pwm_us", "actuator_outputs", (0,))
    _, _, notes = log_duties(falcon, _with_throttle(falcon, th, "ulog", {}))
    assert any("not PWM pulse widths" in n for n in notes)
    # ArduPilot CTUN.ThO, expo 0, no battery scaling: spin_min + (spin_max - spin_min) ThO
    th = Throttle(t, np.array([[0.5], [1.0]]), "thrust", "CTUN.ThO")
    _, duty, _ = log_duties(falcon, _with_throttle(
        falcon, th, "dataflash", {"MOT_THST_EXPO": 0.0, "MOT_SPIN_MIN": 0.15,
                                  "MOT_SPIN_MAX": 0.95}))
    assert duty[:, 5] == pytest.approx([0.55, 0.95])
    # PX4 collective thrust with THR_MDL_FAC 0.3: u from (1-f) u + f u^2 = t
    th = Throttle(t, np.array([[0.5], [0.0]]), "thrust", "vehicle_thrust_setpoint")
    _, duty, _ = log_duties(falcon, _with_throttle(falcon, th, "ulog", {"THR_MDL_FAC": 0.3}))
    u = (-0.7 + np.sqrt(0.49 + 4 * 0.3 * 0.5)) / 0.6
    idle = float(np.mean(falcon.idle_duty))
    assert duty[0, 3] == pytest.approx(idle + (1 - idle) * u)


def test_figure_section_and_cli(tmp_path, falcon, stair):
    path = write_ulog(spoolup(falcon, levels=(0.425, 0.625), hold_s=2.0), tmp_path / "s.ulg")
    fig = tmp_path / "spectrogram.png"
    r = vibration_analysis(falcon, path, figure=fig)
    assert r["figure"] == str(fig) and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*.part"))
    sec = vibration_section(r)
    table = sec.blocks[1]
    assert len(table.rows) == sum(len(b["matched"]) + len(b["unmatched"]) for b in r["bins"])
    assert sum(row[4].plain() == "unmatched" for row in table.rows) == 2
    res = runner.invoke(app, ["filters", "falcon-v5", "--log", str(path), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert "IMU_GYRO_NF0_FRQ" in out["parameters"] and len(out["vibration"]["bins"]) == 2
    res = runner.invoke(app, ["filters", "falcon-v5", "--log", str(path)])
    assert res.exit_code == 0 and "Peaks per throttle bin" in res.stdout
    res = runner.invoke(app, ["filters", "falcon-v5", "--figure", str(fig)])
    assert res.exit_code == 1 and "--log" in res.output
    bad = tmp_path / "nogyro.ulg"
    write_ulog(stair, bad, with_gyro=False)
    res = runner.invoke(app, ["filters", "falcon-v5", "--log", str(bad)])
    assert res.exit_code == 1 and "nogyro.ulg" in res.output and "sensor_gyro_fifo" in res.output


def test_real_px4_sample_runs_as_far_as_it_goes(falcon):
    """sample.ulg (../shared/data; skipped when absent): sensor_combined at ~248 Hz, disarmed
    (900 us): one bin at duty 0, the rate's limit in the notes, a JSON-safe result."""
    from cases import shared_data

    r = vibration_analysis(falcon, shared_data("logs", "px4", "sample.ulg"))
    assert r["gyro"] == "sensor_combined" and [b["throttle_low"] for b in r["bins"]] == [0.0]
    assert r["peak_rule"]["max_hz"] == pytest.approx(0.95 * 0.5 * r["rate_hz"], abs=0.1)
    assert any("not seen" in n for n in r["notes"])
    assert r["bins"][0]["predicted"] == []  # disarmed: no rotor turns
    assert any("not predicted" in n for n in r["notes"])
    json.dumps(r, allow_nan=False)


def test_heterogeneous_units_each_their_own_peak(tmp_path):
    """kruk with its front coaxial unit 0.12 duty above the others (a heavy nose): the
    front rotors' fundamental is matched to the front unit, the others' to the single units
    (and the rear unit), each within the resolution of its truth."""
    kruk = load_vehicle("kruk")
    s = spoolup(kruk, levels=(0.45,), hold_s=6.0, offsets={"front": 0.12})
    r = vibration_analysis(kruk, write_ulog(s, tmp_path / "kruk.ulg"))
    df = r["resolution_hz"]
    b = r["bins"][0]
    front = s.truth[0]["front upper"][0]
    rest = s.truth[0]["front-right"][0]
    assert front - rest > 10
    fund = [p for p in b["matched"] if p["harmonic"] == "fundamental"]
    assert len(fund) == 2
    for p in fund:
        truth = s.truth[0][p["rotor"]][0]
        assert abs(p["hz"] - truth) <= df
        rotors = {p["rotor"], *p["also"]}
        if abs(p["hz"] - front) <= df:
            assert rotors == {"front upper", "front lower"}
        else:
            assert rotors == {"front-right", "rear-right", "rear-left", "front-left",
                              "rear upper", "rear lower"}


def test_commands_and_collective_thrust_end_to_end(tmp_path, falcon):
    """PX4 actuator_motors over PWM_MAIN_MIN/MAXn and ArduPilot CTUN.ThO (expo 0, spin 0..1:
    the duty itself) give the same matches as the PWM outputs."""
    s = spoolup(falcon, levels=(0.525,), hold_s=4.0)
    params = {f"PWM_MAIN_MIN{m + 1}": 1100 for m in range(8)} | {
        f"PWM_MAIN_MAX{m + 1}": 1900 for m in range(8)}
    px4 = vibration_analysis(falcon, write_ulog(s, tmp_path / "m.ulg", throttle="motors",
                                                params=params))
    ardu = vibration_analysis(falcon, write_dataflash(
        s, tmp_path / "c.bin", gyro="gyr", ctun=True,
        params={"MOT_THST_EXPO": 0.0, "MOT_SPIN_MIN": 0.0, "MOT_SPIN_MAX": 1.0}))
    truth = s.truth[0]["front-right upper"]
    for r in (px4, ardu):
        b = _bin_of(r, 0.525)
        assert sorted(round(p["hz"]) for p in b["matched"]) == [round(truth[0]),
                                                                round(truth[1])]
        assert b["throttle_mean"] == pytest.approx(0.525, abs=1e-3)


def test_a_ramp_smears_and_says_so(falcon):
    """A continuous spool-up from 0.3 to 0.8 duty in 30 s: in every bin the fundamental
    (which sweeps about 10 Hz there) is found inside its predicted band and matched, and
    the sweep is said."""
    fs, T = 2000.0, 30.0
    t = np.arange(int(T * fs)) / fs
    duty = 0.3 + 0.5 * t / T
    u = falcon.units[0]
    coarse = t[::20]
    f = np.interp(t, coarse, [u.rotors.hz([d, d], 16.8)[0] for d in duty[::20]])
    phase = 2 * np.pi * np.cumsum(f) / fs
    rng = np.random.default_rng(0)
    xyz = rng.normal(0, 0.002, (t.size, 3)) + 0.05 * np.sin(phase[:, None] + [0.0, 1.0, 2.0])
    res = analyse_vibration(falcon, _log(t, xyz, duty)).to_dict()
    assert len(res["bins"]) == 10
    df = res["resolution_hz"]
    for b in res["bins"]:
        band = next(p for p in b["predicted"] if p["rotor"] == "front-right upper"
                    and p["harmonic"] == "fundamental")
        fund = [p for p in b["matched"] if p["harmonic"] == "fundamental"]
        assert len(fund) == 1 and band["low_hz"] - df <= fund[0]["hz"] <= band["high_hz"] + df
        assert b["sweep_hz"] > 4 * df
    assert any("sweeps more than" in n for n in res["notes"])


def test_the_report_shows_the_vibration_and_its_spectrogram(tmp_path, falcon):
    """A filters.json with its vibration part (rotortune filters --log --json) and the
    spectrogram beside it: the HTML report's gyro filters section holds both."""
    from rotortune.report.html import build_report

    runs = tmp_path / "runs" / "filters"
    runs.mkdir(parents=True)
    log = write_ulog(spoolup(falcon, levels=(0.425, 0.625), hold_s=2.0), tmp_path / "s.ulg")
    res = runner.invoke(app, ["filters", "falcon-v5", "--log", str(log), "--figure",
                              str(runs / "spectrogram.png"), "--json"])
    assert res.exit_code == 0, res.output
    (runs / "filters.json").write_text(res.stdout)
    html = build_report(tmp_path / "runs").read_text(encoding="utf-8")
    assert "Peaks per throttle bin" in html and "blade pass" in html
    assert html.count("unmatched") >= 2 and "data:image/png;base64" in html
