"""The random plants: per-sample seeding, the stated distributions, the kernel arrays."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from rotortune.airframe.vehicle import load_vehicle
from rotortune.campaign.plants import (
    Distributions,
    PlantSamples,
    draw,
    mean_arm_m,
    sample_options,
    sample_rng,
    sample_vehicle,
    scaled_unit_params,
)
from rotortune.pipeline.reference import reference_folder
from rotortune.propulsion.compiled import pack, unit_forces
from rotortune.propulsion.model_file import load_model
from rotortune.sim.run import compiled


@pytest.fixture(scope="module")
def cv():
    return compiled(load_vehicle("kruk"))


@pytest.fixture(scope="module")
def many(cv):
    return draw(cv, seed=11, indices=range(2000))


def test_sample_i_is_numpy_spawn_child_i_whatever_else_is_drawn(cv, many):
    children = np.random.SeedSequence(11).spawn(8)
    for i in (0, 7):
        assert sample_rng(11, i).uniform() == np.random.default_rng(children[i]).uniform()
    alone = draw(cv, 11, [1234, 3])
    assert alone.sample(0) == many.sample(1234)
    assert alone.sample(1) == many.sample(3)
    assert draw(cv, 12, [3]).sample(0) != many.sample(3)


def test_round_trip_through_plain_numbers(many):
    rows = [many.sample(i) for i in (0, 5, 9)]
    back = PlantSamples.from_dicts(rows)
    assert [back.sample(i) for i in range(3)] == rows
    assert back.compute_delay.dtype == bool and back.noise_seed.dtype == np.int64


def test_scalar_factors_follow_their_stated_distributions(cv, many):
    d = Distributions()
    # Kolmogorov-Smirnov against the stated laws (2000 draws: a wrong law is seen)
    assert stats.kstest(many.mass_scale, stats.uniform(1 - d.mass, 2 * d.mass).cdf).pvalue > 1e-3
    assert stats.kstest(np.log(many.lag_scale),
                        stats.uniform(-np.log(2), 2 * np.log(2)).cdf).pvalue > 1e-3
    assert stats.kstest(np.log(many.noise_scale),
                        stats.uniform(-np.log(2), 2 * np.log(2)).cdf).pvalue > 1e-3
    assert stats.kstest(many.voltage_v, stats.uniform(
        cv.voltage_empty_v, cv.voltage_full_v - cv.voltage_empty_v).cdf).pvalue > 1e-3
    assert stats.binomtest(int(many.compute_delay.sum()), len(many), 0.5).pvalue > 1e-3
    assert np.bincount(many.weak_unit, minlength=cv.n_units).min() > 0.8 * 2000 / cv.n_units
    arm = mean_arm_m(cv)
    assert np.abs(many.com_offset_m[:, :2]).max() <= 0.02 * arm
    assert np.abs(many.com_offset_m[:, 2]).max() <= 0.05 * arm
    assert np.abs(many.com_offset_m[:, 2]).max() > 0.045 * arm


def test_unit_factors_and_the_weak_unit(cv, many):
    rows = np.arange(len(many))
    weak = many.weak_unit
    others = np.ones_like(many.thrust_scale, dtype=bool)
    others[rows, weak] = False
    assert many.thrust_scale[others].min() >= 0.95 and many.thrust_scale[others].max() <= 1.05
    assert many.torque_scale[others].min() >= 0.9 and many.torque_scale[others].max() <= 1.1
    assert many.weak_factor.min() >= 0.85 and many.weak_factor.max() <= 1.0
    # the weak unit's thrust over its torque factor: its own spread only, the loss cancels
    ratio = many.thrust_scale[rows, weak] / many.torque_scale[rows, weak]
    assert ratio.min() >= 0.95 / 1.1 - 1e-12 and ratio.max() <= 1.05 / 0.9 + 1e-12
    assert many.thrust_scale[rows, weak].min() < 0.95 * 0.87


def test_inertia_tensors_are_rigid_bodies_within_the_stated_spread(cv, many):
    nominal = np.linalg.eigvalsh(cv.inertia)
    tensors = many.inertia
    assert np.allclose(tensors, np.transpose(tensors, (0, 2, 1)))
    moments = np.linalg.eigvalsh(tensors)  # ascending, as the nominal's
    assert moments.min() > 0
    assert np.all(moments[:, 2] <= moments[:, 0] + moments[:, 1] + 1e-12)  # triangle
    assert moments.max(axis=0) == pytest.approx(np.minimum(1.3 * nominal, nominal.sum()),
                                                rel=0.05)
    # the principal axes turn by at most 5 deg (moments kept: their axes stay apart)
    turned = draw(cv, 11, range(500), Distributions(inertia=0.0)).inertia
    assert np.linalg.eigvalsh(turned) == pytest.approx(np.tile(nominal, (500, 1)), rel=1e-9)
    axes0, axes = np.linalg.eigh(cv.inertia)[1], np.linalg.eigh(turned)[1]
    cosines = np.abs(np.einsum("ij,nij->nj", axes0, axes))
    tilt = np.rad2deg(np.arccos(np.clip(cosines.min(axis=1), 0, 1)))
    assert tilt.max() <= 5.0 + 1e-6 and tilt.max() > 4.0
    assert np.abs(tensors[:, 0, 1]).max() > 1e-3  # products of inertia appear


@pytest.mark.parametrize("name, point", [("single", (0.6, 0.0)), ("coaxial", (0.6, 0.45))])
def test_scaled_models_scale_their_thrust_and_torque_exactly(name, point):
    model = load_model(reference_folder("kruk") / "models" / f"{name}.json")
    p = pack(model)
    q = scaled_unit_params(p, np.array([0, len(p)]), np.array([0.93]), np.array([1.07]))
    du, dl = point
    x = np.array([[du, 23.4]] if name == "single" else [[du, dl, 23.4]])
    t, tq, c = unit_forces(q, du, dl, 23.4)
    assert t == pytest.approx(0.93 * model.evaluate(x, "thrust_n")[0], rel=1e-12)
    assert tq == pytest.approx(1.07 * model.evaluate(x, "torque_nm")[0], rel=1e-12)
    assert c == pytest.approx(unit_forces(p, du, dl, 23.4)[2], rel=1e-15)


def test_a_sample_changes_the_true_plant_not_the_controller(cv, many):
    s = sample_vehicle(cv, many, 4)
    assert np.array_equal(s.inertia, many.inertia[4])
    assert np.allclose(s.inertia @ s.inertia_inv, np.eye(3))
    assert np.allclose(s.unit_arm, cv.unit_arm - many.com_offset_m[4])
    for name in ("pinv", "hover_thrust_n", "px4_mix", "ap_factors", "idle_duty", "mass_kg"):
        assert np.array_equal(getattr(s, name), getattr(cv, name))
    assert s.tables is cv.tables
    o = sample_options(cv, many, 4)
    assert o.motor_lag_s == pytest.approx(tuple(many.lag_scale[4] * np.array(cv.motor_lag_s)))
    assert o.voltage_v == many.voltage_v[4] and o.compute_delay == bool(many.compute_delay[4])
    assert o.noise_scale == many.noise_scale[4]
