"""The bundled reference data is what its generator and the fitting pipeline make."""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import load_vehicle
from rotortune.bench.noise import estimate_noise
from rotortune.bench.table import read_bench_file
from rotortune.pipeline.reference import build_reference, reference_folder
from rotortune.propulsion.model_file import load_model


@pytest.mark.parametrize("name", ["kruk", "falcon-v5"])
def test_bundled_files_are_reproduced_by_the_generator(name, tmp_path):
    build_reference(name, tmp_path)
    src = reference_folder(name)
    for csv in sorted((src / "bench").glob("*.csv")):
        assert (tmp_path / "bench" / csv.name).read_text() == csv.read_text(), csv.name
    for js in sorted((src / "models").glob("*.json")):
        a, b = load_model(js), load_model(tmp_path / "models" / js.name)
        assert a.family == b.family and a.outputs == b.outputs
        assert a.rotor_speed is not None and b.rotor_speed is not None
        np.testing.assert_allclose(np.array(a.rotor_speed, float), np.array(b.rotor_speed, float),
                                   rtol=1e-7, atol=1e-9)
        if a.family == "polynomial":  # a linear least-squares fit: unique, to rounding
            for left, right in zip(a.to_dict().values(), b.to_dict().values()):
                if isinstance(left, dict):
                    for k in left:
                        np.testing.assert_allclose(left[k], right[k], rtol=1e-7, atol=1e-9)
                else:
                    np.testing.assert_allclose(left, right, rtol=1e-7, atol=1e-9)
            continue
        # a Takagi-Sugeno fit's parameters are nearly unidentifiable along flat directions of
        # centres and widths; the fit's pull towards the clustering gives it one minimum,
        # reached to the solver's tolerance, so another CPU's rounding moves its predictions
        # by ~1e-5 of its own fit error at most (measured across OpenBLAS kernels and seeds;
        # AMD EPYC against Intel Xeon once gave 3 % with the unpulled fit): 0.1 % allowed
        lo, hi = np.array(a.validity.lower), np.array(a.validity.upper)
        x = np.random.default_rng(0).uniform(lo, hi, (4000, len(lo)))
        for out in a.outputs:
            key = out.split("_")[0]
            rmse = next(v for k, v in a.report[key].items() if k.startswith("rmse_"))
            gap = np.abs(a.evaluate(x, out) - b.evaluate(x, out)).max()
            assert gap < 1e-3 * rmse, (js.name, out, gap, rmse)
    # the stand log of the "true" vehicle: the same recording (to its printed digits), and
    # labelled as synthetic
    log = next((src / "logs").glob("stand-*.csv"))
    np.testing.assert_allclose(np.loadtxt(tmp_path / "logs" / log.name, delimiter=",", skiprows=1),
                               np.loadtxt(log, delimiter=",", skiprows=1), atol=2e-4)
    assert "not a recording of real hardware" in (src / "logs" / "README.md").read_text()


@pytest.mark.parametrize("name", ["kruk", "falcon-v5"])
def test_vehicle_sensor_noise_is_what_its_vibration_log_gives(name):
    est = estimate_noise(read_bench_file(reference_folder(name) / "bench" / "vibration.csv",
                                         require=()))
    noise = load_vehicle(name).spec.sensors.noise
    got = est.sensor_noise()
    assert noise.rate_rad_s == pytest.approx(got["rate_rad_s"], rel=0.05)
    assert noise.attitude_rad == pytest.approx(got["attitude_rad"], rel=0.05)


@pytest.mark.parametrize("name", ["kruk", "falcon-v5"])
def test_bundled_models_cover_the_battery_range(name):
    v = load_vehicle(name)
    bat = v.spec.battery
    for u in v.units:
        lo, hi = u.model.validity.lower[-1], u.model.validity.upper[-1]
        # the bench sagged below the empty voltage and reached close to the full voltage
        assert lo <= bat.voltage_empty_v and hi >= 0.98 * bat.voltage_full_v
        assert u.model.report["thrust"]["r2"] > 0.999
