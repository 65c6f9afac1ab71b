"""Electrical rpm: a speed column read through the motor's pole pairs, and a speed no propeller
turns at refused with the pointer to --motor-poles."""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.bench.data import MAX_ROTOR_RPM, load_bench
from rotortune.bench.synthetic import MotorPropeller, step_test, write_tyto_csv
from rotortune.core.errors import InputError
from rotortune.propulsion.fit import fit_unit

MOTOR = MotorPropeller(kv_rpm_per_v=400, resistance_ohm=0.08, no_load_current_a=0.8,
                       thrust_coeff=2.4169e-05, torque_coeff=4.834e-07)
POLES = 14  # a 12N14P motor: 7 pole pairs


def _files(tmp_path, factor):
    files = []
    for v in (25.2, 21.0):
        rec = step_test([MOTOR], v, seed=int(v))
        truth = rec["rpm"].copy()
        rec = {k: a for k, a in rec.items() if not k.startswith("truth_")}
        rec["rpm"] = np.round(truth * factor)  # what a phase sensor counts
        files.append(write_tyto_csv(tmp_path / f"m_{v:.1f}v.csv", rec))
    return files


def test_electrical_rpm_is_divided_by_the_pole_pairs(tmp_path):
    files = _files(tmp_path, POLES / 2)
    (tmp_path / "mechanical").mkdir()
    mech = load_bench(_files(tmp_path / "mechanical", 1.0))  # the same rotor, its own speed
    data = load_bench(files, motor_poles=POLES)
    np.testing.assert_allclose(data.rpm, mech.rpm, atol=0.5)  # to the recorded rounding
    assert any("divided by 7 pole pairs (14 poles)" in a for a in data.assumptions)
    # the rotor frequencies the filters take come out the same as from a mechanical sensor
    a, b = fit_unit(data).rotor_speed, fit_unit(mech).rotor_speed
    np.testing.assert_allclose(np.array(a, float), np.array(b, float), rtol=1e-3, atol=0.1)


def test_electrical_rpm_without_poles_is_refused_by_name(tmp_path):
    files = _files(tmp_path, POLES / 2)
    top = float(load_bench(files, motor_poles=POLES).rpm.max()) * POLES / 2
    assert top > MAX_ROTOR_RPM  # ~70,000 eRPM for a 10,000 rpm rotor
    with pytest.raises(InputError, match="give --motor-poles N") as exc:
        load_bench(files)
    assert "m_25.2v.csv" in str(exc.value) and "beyond any propeller" in str(exc.value)


@pytest.mark.parametrize("poles", [0, 7, -2])
def test_pole_counts_are_checked(tmp_path, poles):
    with pytest.raises(InputError, match="even number of magnet poles"):
        load_bench(_files(tmp_path, 1.0), motor_poles=poles)
