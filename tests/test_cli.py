"""The command line: JSON summaries, located errors with exit code 1, usage errors 2."""
from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from cases import shared_data
from rotortune.cli import app
from rotortune.pipeline.reference import reference_folder

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_bench_fit_json_on_the_shared_rcbenchmark_files(tmp_path):
    folder = shared_data("bench", "rcbenchmark-1520")
    out = tmp_path / "a1.json"
    r = invoke("bench", "fit", folder / "a1_7.csv", folder / "a1_11.csv", "--out", out,
               "--report", tmp_path / "a1.png", "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["kind"] == "single" and s["rows"] == 20 and len(s["voltages_v"]) == 2
    assert s["thrust"]["r2"] >= 0.98 and s["torque"] is None
    assert set(s["thrust"]) == {"rmse_n", "r2", "max_err_n", "lovo_rmse_n"}
    assert s["model"] == str(out) and out.exists() and (tmp_path / "a1.png").stat().st_size > 0
    assert any("supply current limit" in a for a in s["assumptions"])


@pytest.mark.slow
def test_bench_fit_bundled_coaxial(tmp_path):
    bench = reference_folder("falcon-v5") / "bench"
    files = sorted(bench.glob("coaxial_*.csv"))
    r = invoke("bench", "fit", *files, "--kind", "coaxial", "--out", tmp_path / "c.json",
               "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["kind"] == "coaxial" and len(s["voltages_v"]) == 3
    assert {c["family"] for c in s["candidates"]} == {"takagi-sugeno", "polynomial"}
    assert s["torque"]["r2"] > 0.99


def test_human_output_lists_assumptions(tmp_path):
    bench = reference_folder("kruk") / "bench"
    r = invoke("bench", "fit", *sorted(bench.glob("single_*.csv")), "--out",
               tmp_path / "s.json")
    assert r.exit_code == 0, r.output
    assert "thrust [kgf]" in r.stdout and "leave-one-voltage-out" in r.stdout


def test_input_error_is_one_located_message(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("Time (s),ESC signal (µs),Thrust (N),Voltage (V)\n0,1100,0.5,12\n"
                   "1,1200,oops,12\n")
    out = tmp_path / "m.json"
    r = invoke("bench", "fit", bad, "--out", out)
    assert r.exit_code == 1
    assert f"{bad}:3" in r.stderr and "Thrust (N)" in r.stderr and "oops" in r.stderr
    assert "Traceback" not in r.output and not out.exists()
    assert list(tmp_path.iterdir()) == [bad]  # nothing half-written


def test_usage_errors_exit_2(tmp_path):
    assert invoke("bench", "fit").exit_code == 2
    assert invoke("bench", "fit", "x.csv", "--kind", "triple").exit_code == 2
    assert invoke("nonsense").exit_code == 2


def test_vehicle_show_json_and_bad_file(tmp_path):
    r = invoke("vehicle", "show", "kruk", "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["name"] == "Kruk" and s["motors"] == 8
    full = s["battery_full"]
    assert len(full["units"]) == 6 and full["can_hover"]
    assert len(full["effectiveness"]["matrix"]) == 4 and len(full["effectiveness"]["columns"]) == 8
    assert set(full["authority_nm"]) == {"roll", "pitch", "yaw"}
    r = invoke("vehicle", "show", tmp_path / "missing.yaml")
    assert r.exit_code == 1 and "not found" in r.stderr
    text = invoke("vehicle", "show", "falcon-v5")
    assert text.exit_code == 0 and "effectiveness matrix" in text.stdout


def test_noise_and_lag_commands(tmp_path):
    bench = reference_folder("kruk") / "bench"
    r = invoke("bench", "noise", bench / "vibration.csv", "--out", tmp_path / "n.yaml",
               "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert set(s["sensors"]["noise"]) == {"rate_rad_s", "attitude_rad"}
    assert (tmp_path / "n.yaml").exists()
    r = invoke("bench", "lag", bench / "lag.csv", "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["rise_s"] == pytest.approx(0.06, rel=0.1)
    assert s["fall_s"] == pytest.approx(0.09, rel=0.1)


@pytest.mark.slow
def test_demo_writes_its_outputs(demo_run):
    s, folder = demo_run.result, demo_run.folder
    assert set(s["fits"]) == {"coaxial"}
    for name in ("vehicle.yaml", "vehicle-summary.json", "noise.yaml", "demo.json",
                 "models/coaxial.json", "figures/fit-coaxial.png", "gains.yaml",
                 "tuning-report/tuning.json", "figures/full-manoeuvre-tuned-gains.png",
                 "verify/verify.json", "verify/comparison.png", "vehicle.calibrated.yaml",
                 "tuning-report-calibrated/tuning.json", "gains.params", "report.html"):
        assert (folder / name).exists(), name
    assert s["summary"]["battery_full"]["can_hover"]
    assert s["full_manoeuvre_ise"]["stable"] == [True, True]
    # the calibration finds the bundled log's "true" vehicle (logs/README.md): 1.2 x inertia
    cal = s["verify"]["calibration"]
    assert cal["values"]["inertia_scale"] == pytest.approx(1.2, rel=0.05)
    assert cal["cost_after"] < 0.2 * cal["cost_before"]
    # the exported file holds the tuned gains the re-tune wrote
    from rotortune.control.gains import load_gains
    from rotortune.firmware.files import read_params

    firmware, params = read_params(folder / "gains.params")
    tuned = load_gains(folder / "gains.yaml")
    assert firmware == "px4" and tuned.structure == "px4"
    for name, value in tuned.params.items():
        assert params[name] == pytest.approx(value, rel=1e-6), name
    for step in range(1, 11):  # every step shown as it ran
        assert f"[{step}/10] " in demo_run.stderr, step


def test_demo_input_errors(tmp_path):
    r = invoke("demo", "--vehicle", "nope", "--out", tmp_path / "d")
    assert r.exit_code == 1 and "falcon-v5" in r.stderr  # lists the bundled vehicles
    r = invoke("demo", "--firmware", "betaflight", "--out", tmp_path / "d")
    assert r.exit_code == 2 and "--firmware" in r.stderr  # a choice the parser knows
    assert list(tmp_path.iterdir()) == []


def test_noise_written_into_a_copy_of_the_vehicle_file(tmp_path):
    bench = reference_folder("falcon-v5") / "bench"
    new = tmp_path / "sub" / "falcon-noise.yaml"
    r = invoke("bench", "noise", bench / "vibration.csv", "--vehicle", "falcon-v5")
    assert r.exit_code == 1
    r = invoke("bench", "noise", bench / "vibration.csv", "--vehicle", "falcon-v5", "--out", new)
    assert r.exit_code == 0, r.output
    from rotortune.airframe.vehicle import load_vehicle

    v, ref = load_vehicle(new), load_vehicle("falcon-v5")
    est = json.loads(invoke("bench", "noise", bench / "vibration.csv", "--json").stdout)
    assert v.spec.sensors.noise.rate_rad_s == pytest.approx(est["sensors"]["noise"]["rate_rad_s"])
    assert v.spec.sensors.noise.altitude_m == ref.spec.sensors.noise.altitude_m  # kept
    assert v.units[0].model.to_dict() == ref.units[0].model.to_dict()  # model paths rebased
    assert sorted(p.name for p in new.parent.iterdir()) == ["falcon-noise.yaml"]


def test_sim_writes_trajectory_and_figure(tmp_path):
    r = invoke("sim", "falcon-v5", "--scenario", "pitch-doublet", "--out", tmp_path / "s",
               "--seed", "2", "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["stable"] and s["plant"] == "pitch" and s["steps"] == 1600
    assert set(s["ise"]) == {"pitch"} and s["ise"]["pitch"] > 0
    assert (tmp_path / "s" / "trajectory.csv").exists()
    assert (tmp_path / "s" / "trajectory.png").read_bytes()[:4] == b"\x89PNG"
    full = json.loads(invoke("sim", "kruk", "--scenario", "roll-step", "--plant", "full",
                             "--out", tmp_path / "f", "--json").stdout)
    assert set(full["ise"]) == {"roll", "pitch", "yaw", "vertical"}


def test_sim_input_errors(tmp_path):
    r = invoke("sim", "kruk", "--scenario", "roll-doublet", "--out", tmp_path)
    assert r.exit_code == 1 and "roll-step" in r.stderr  # lists the builtins
    r = invoke("sim", "kruk", "--scenario", "roll-step", "--motor-lag", "0.05", "--out", tmp_path)
    assert r.exit_code == 1 and "--motor-lag" in r.stderr
    assert invoke("sim", "kruk", "--scenario", "roll-step", "--plant", "orbit").exit_code == 2
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_tune_one_loop_and_score_hand_gains(tmp_path):
    out = tmp_path / "g.yaml"
    r = invoke("tune", "falcon-v5", "--stage", "axis", "--axis", "roll", "--budget", "2",
               "--out", out, "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert [st["name"] for st in s["stages"]] == ["roll.rate", "roll.angle"]
    assert s["loops"]["roll"]["margins"]["inner"]["ok"] and out.exists()
    assert (tmp_path / "g-report" / "tuning.json").exists()
    r = invoke("tune", "falcon-v5", "--stage", "axis", "--axis", "pitch", "--budget", "0",
               "--set", "pitch.rate.p=0.3", "--out", tmp_path / "h.yaml", "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["loops"]["pitch"]["gains"]["rate"]["p"] == 0.3
    r = invoke("tune", "falcon-v5", "--set", "pitch.rate.p=x", "--out", tmp_path / "x.yaml")
    assert r.exit_code == 1 and "--set" in r.stderr


def test_log_info_on_the_shared_logs(tmp_path):
    ulg = shared_data("logs", "px4", "sample.ulg")
    r = invoke("log", "info", ulg, "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["format"] == "ulog" and "vehicle_attitude" in d["streams"]
    bad = tmp_path / "empty.ulg"
    bad.write_bytes(b"")
    r = invoke("log", "info", bad)
    assert r.exit_code == 1 and str(bad) in r.stderr
    stand = shared_data("stand", "efrei-1dof", "trip_2023-03-22-11h40.csv")
    r = invoke("log", "info", stand, "--columns",
               "time=Time (ms):ms,pitch_sp=Consigne Angle (°):deg,"
               "pitch=Position Angulaire X (°):deg",
               "--json")
    assert r.exit_code == 0, r.output
    assert list(json.loads(r.stdout)["axes"]) == ["pitch"]
