"""Shared fixtures of the propulsion tests: synthetic bench files with a known truth.

The motor and noise are those of the bundled Kruk reference (rotortune/data/kruk/
synthetic.yaml), written out here so the tests do not change when the reference does. Fits are
session-scoped: a coaxial `fit_unit` runs four Takagi-Sugeno fits (LOVO) and takes seconds.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from rotortune.bench.data import BenchData, load_bench
from rotortune.bench.synthetic import (
    BenchTruth,
    MotorPropeller,
    Noise,
    step_test,
    unit_truth,
    write_tyto_csv,
)
from rotortune.propulsion.fit import fit_unit

KRUK_MOTOR = MotorPropeller(kv_rpm_per_v=400, resistance_ohm=0.08, no_load_current_a=0.8,
                            thrust_coeff=2.4169e-05, torque_coeff=4.834e-07, dead_zone=0.05)
SINGLE_NOISE = Noise(thrust_n=0.05, torque_nm=0.003, current_a=0.05, voltage_v=0.005)
COAXIAL_NOISE = Noise(thrust_n=0.08, torque_nm=0.004, current_a=0.08, voltage_v=0.005)
BATTERIES_V = (25.2, 23.1, 21.0)


@dataclass(frozen=True)
class Bench:
    """Bench data read back from synthetic files, with the generator behind it."""

    data: BenchData
    motors: tuple[MotorPropeller, ...]
    noise: Noise
    files: tuple[Path, ...]

    def truth(self) -> BenchTruth:
        """Noise-free outputs at the data's (measured) inputs: what a model should predict."""
        return unit_truth(self.motors, self.data.duty, self.data.voltage_v)


def write_bench(folder: Path, motors, noise: Noise, batteries_v=BATTERIES_V, *, seed: int = 0,
                duties=None) -> Bench:
    """One step test per battery voltage, written as Tyto CSV and read with `load_bench`."""
    folder.mkdir(parents=True, exist_ok=True)
    name = "single" if len(motors) == 1 else "coaxial"
    files = []
    for j, v in enumerate(batteries_v):
        rec = step_test(motors, v, noise=noise, seed=seed + j, duties=duties)
        rec = {k: a for k, a in rec.items() if not k.startswith("truth_")}
        files.append(write_tyto_csv(folder / f"{name}_{v:.1f}v.csv", rec))
    return Bench(load_bench(files), tuple(motors), noise, tuple(files))


@pytest.fixture(scope="session")
def make_bench():
    """`write_bench`, for tests that need other voltages or duties (test modules cannot import
    conftest under --import-mode=importlib)."""
    return write_bench


@pytest.fixture(scope="session")
def single_bench(tmp_path_factory) -> Bench:
    return write_bench(tmp_path_factory.mktemp("single"), [KRUK_MOTOR], SINGLE_NOISE)


@pytest.fixture(scope="session")
def coaxial_bench(tmp_path_factory) -> Bench:
    return write_bench(tmp_path_factory.mktemp("coaxial"), [KRUK_MOTOR, KRUK_MOTOR],
                       COAXIAL_NOISE)


@pytest.fixture(scope="session")
def single_fit(single_bench):
    return fit_unit(single_bench.data)


@pytest.fixture(scope="session")
def coaxial_auto_fit(coaxial_bench):
    return fit_unit(coaxial_bench.data)


@pytest.fixture(scope="session")
def coaxial_ts_fit(coaxial_bench):
    return fit_unit(coaxial_bench.data, family="takagi-sugeno")


@pytest.fixture(scope="session")
def coaxial_poly_fit(coaxial_bench):
    return fit_unit(coaxial_bench.data, family="polynomial")

