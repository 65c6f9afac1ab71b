"""A coaxial rig measured at one battery voltage, on the diagonal (both motors driven from one
command): the models stay physical in voltage and say where they extrapolate.

The reference is the synthetic bench generator's noise-free truth (`unit_truth`), whose motor
physics (back-EMF, winding resistance, dead zone) is not the models' voltage rule: the rule
is checked against it, not against itself.
"""
from __future__ import annotations

import numpy as np
import pytest

from cases import bundled_copy
from rotortune.airframe.effectiveness import operating_point
from rotortune.airframe.vehicle import load_vehicle
from rotortune.bench.data import load_bench
from rotortune.bench.synthetic import MotorPropeller, Noise, step_test, unit_truth, write_tyto_csv
from rotortune.core.units import G0
from rotortune.propulsion.compiled import evaluate_many, pack, reduce_at_voltage
from rotortune.propulsion.fit import fit_unit
from rotortune.propulsion.model import voltage_scale
from rotortune.propulsion.model_file import load_model, save_model
from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel

# a 12S rig: 110 kV motors, about 17 N per rotor at 48 V
MOTOR = MotorPropeller(kv_rpm_per_v=110, resistance_ohm=0.15, no_load_current_a=0.5,
                       thrust_coeff=2.4169e-05, torque_coeff=4.834e-07,
                       dead_zone=0.05).scaled_to(17.0, 48.0)
NOISE = Noise(thrust_n=0.1, torque_nm=0.005, current_a=0.1, voltage_v=0.01)


def diagonal_sweep(folder, motors=(MOTOR, MOTOR), battery_v=48.0, name="coax48.csv"):
    """Up and down a duty ramp, both motors at one duty, one battery sagging under load."""
    g = np.linspace(0.0, 1.0, 31)
    d = np.concatenate([g, g[::-1]])
    rec = step_test(list(motors), battery_v, duties=np.column_stack([d, d]),
                    internal_resistance_ohm=0.1, noise=NOISE, seed=3)
    rec = {k: a for k, a in rec.items() if not k.startswith("truth_")}
    return load_bench(write_tyto_csv(folder / name, rec))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    return diagonal_sweep(tmp_path_factory.mktemp("coax48"))


@pytest.fixture(scope="module", params=["takagi-sugeno", "polynomial"])
def model(request, sweep):
    return fit_unit(sweep, family=request.param)


def test_one_level_binds_every_family(sweep, model):
    level, level_v = sweep.voltage_levels()
    assert len(level_v) == 1 and np.ptp(sweep.voltage_v) > 0.5  # one level, sagging
    if isinstance(model, TakagiSugenoModel):
        for coef in model.consequents.values():
            np.testing.assert_array_equal(coef[:, 2], 0.0)  # no voltage slope in any rule
    else:
        assert model.orders[-1] == 0
    notes = " | ".join(model.report["assumptions"])
    assert "normalised to" in notes and "voltage rule" in notes
    assert model.report["voltage_rule"].startswith("beyond the bench's voltages")


@pytest.mark.parametrize("volts", [42.0, 44.4, 46.0, 48.0, 50.4])
def test_thrust_follows_the_physics_across_the_battery(model, volts):
    """Against the generator (motor physics, not the rule) from empty (42 V) to full (50.4 V):
    the one-battery model that gave 97 N at 42 V now stays within 3 % at mid and full duty."""
    duty = np.array([[0.5, 0.5], [0.8, 0.8], [1.0, 1.0]])
    truth = unit_truth([MOTOR, MOTOR], duty, np.full(3, volts))
    x = np.column_stack([duty, np.full(3, volts)])
    np.testing.assert_allclose(model.evaluate(x, "thrust_n"), truth.thrust_n, rtol=0.03)
    np.testing.assert_allclose(model.evaluate(x, "current_a"), truth.current_a, rtol=0.06,
                               atol=0.25)  # the no-load current does not scale with V²
    # twin rotors at one duty: their torques cancel, to within the bench's noise
    np.testing.assert_allclose(model.evaluate(x, "torque_nm"), truth.torque_nm, atol=3 * 0.005)


def test_thrust_rises_with_voltage_at_every_duty(model):
    volts = np.linspace(36.0, 56.0, 41)
    for d in (0.3, 0.6, 1.0):
        t = model.thrust(np.tile([d, d], (len(volts), 1)), volts)
        assert np.all(np.diff(t) > 0), d
    # the maximum thrust at empty battery is below that at full
    assert model.thrust([1.0, 1.0], 42.0)[0] < model.thrust([1.0, 1.0], 50.4)[0]


def test_compiled_evaluation_applies_the_same_rule(model):
    p = pack(model)
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(0, 1, (200, 2)), rng.uniform(30.0, 60.0, 200)])
    for k, out in enumerate(("thrust_n", "torque_nm", "current_a")):
        np.testing.assert_allclose(evaluate_many(p, x, k), model.evaluate(x, out),
                                   rtol=1e-12, atol=1e-12)
    # the kernels' per-voltage reduction: the rule's factor folded into the coefficients
    for v in (40.0, 48.0, 52.0):
        red = reduce_at_voltage(p, np.array([0, len(p)]), v)
        vc, s = voltage_scale(v, *model.validity.rule_v)
        assert red.shape[0] == 1 and float(s) > 0
        if red[0, 0] == 2.0:  # a coaxial polynomial: evaluated in full (checked above)
            continue
        from rotortune.propulsion.compiled import unit_forces_reduced

        t, q, c = unit_forces_reduced(red, 0, 0.7, 0.7)
        assert t == pytest.approx(float(model.thrust([0.7, 0.7], v)[0]), rel=1e-12)


def test_diagonal_support_flags_every_duty_split(model):
    box = model.validity
    assert box.support == ((0.0, 0.0), (1.0, 1.0)) and not box.measures_split
    assert "yaw torque made by splitting the duties is extrapolated" in " ".join(
        model.report["assumptions"])
    assert model.report["validity"]["measures_split"] is False
    # on the diagonal (and within the band) measured; a yaw split and the far corners not
    duty = np.array([[0.5, 0.5], [0.53, 0.5], [0.6, 0.4], [1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_array_equal(model.extrapolated(duty, 47.8),
                                  [False, False, True, True, True])
    # beyond the bench's voltages: flagged too, even on the diagonal
    assert model.extrapolated([0.5, 0.5], 50.4)[0]


def test_support_survives_the_model_file(model, tmp_path):
    again = load_model(save_model(model, tmp_path / "m.json"))
    assert again.validity == model.validity
    x = np.array([[0.4, 0.4, 42.0], [0.9, 0.9, 50.0]])
    np.testing.assert_array_equal(again.evaluate(x), model.evaluate(x))


def test_a_full_grid_measures_the_split(tmp_path):
    """A bench that swept the duty square: its support is the square, the split measured."""
    from rotortune.propulsion.model import ValidityBox

    g = np.linspace(0.0, 1.0, 9)
    x = np.array([(a, b, 16.0) for a in g for b in g])
    box = ValidityBox.of(x)
    assert box.measures_split and len(box.support) == 4
    assert sorted(box.support) == [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)]
    assert not box.outside(np.array([[0.9, 0.1, 16.0], [0.0, 1.0, 16.0]])).any()


@pytest.fixture(scope="module")
def falcon_on_diagonal(tmp_path_factory):
    """Falcon V5 with its coaxial units modelled from a one-battery (15.4 V) diagonal sweep."""
    folder = tmp_path_factory.mktemp("falcon-diag")
    motor = MotorPropeller(kv_rpm_per_v=920, resistance_ohm=0.12, no_load_current_a=0.5,
                           thrust_coeff=4.4086e-06, torque_coeff=6.980e-08, dead_zone=0.05)
    data = diagonal_sweep(folder, (motor, motor), 15.4, "falcon_coax_15.4v.csv")
    model_path = save_model(fit_unit(data, family="polynomial"), folder / "coax.json")

    def edit(unit):
        unit["model"] = str(model_path)
        unit.pop("rotor", None)

    vehicle = load_vehicle(bundled_copy("falcon-v5", folder / "falcon.yaml", edit))
    return vehicle, motor


def test_vehicle_max_thrust_at_full_and_empty_battery(falcon_on_diagonal):
    """`vehicle show`'s maximum thrust beyond the one bench voltage, against the generator."""
    vehicle, motor = falcon_on_diagonal
    bat = vehicle.spec.battery
    lo, hi = vehicle.units[0].model.validity.lower[-1], vehicle.units[0].model.validity.upper[-1]
    assert hi < bat.voltage_full_v and lo > bat.voltage_empty_v - 1.0  # both beyond the bench
    for volts, bias in ((bat.voltage_full_v, (0.0, 0.05)), (bat.voltage_empty_v, (-0.03, 0.03))):
        p = operating_point(vehicle, volts)
        truth = 4 * float(unit_truth([motor, motor], np.array([[1.0, 1.0]]),
                                     np.array([volts])).thrust_n[0])
        # the loss-free V² rule runs ahead of a motor with winding and battery resistance
        # above the bench's voltages (the documented bias: under 5 % here, full duty 25 %
        # above the sagged full-duty point) and within 3 % below
        assert bias[0] <= p.max_thrust_n / truth - 1.0 <= bias[1], (volts, p.max_thrust_n, truth)
        assert p.can_hover == (p.thrust_to_weight >= 1.0)


def test_vehicle_show_warns_of_the_diagonal_and_the_voltage(falcon_on_diagonal):
    from rotortune.airframe.effectiveness import summarize

    vehicle, _ = falcon_on_diagonal
    warnings = summarize(vehicle).warnings
    for u in vehicle.units:
        assert any(w.startswith(f"unit {u.name}: its bench drove both motors along one duty "
                                "line") for w in warnings), warnings
        assert any(w.startswith(f"unit {u.name}: battery") and "voltage rule" in w
                   for w in warnings), warnings


def test_simulation_counts_the_extrapolated_duty_splits(falcon_on_diagonal):
    from rotortune.sim.run import simulate

    vehicle, _ = falcon_on_diagonal
    tr = simulate(vehicle, "yaw-step", seed=0)
    notes = [n for n in tr.notes if "model extrapolated" in n]
    assert len(notes) == 4, tr.notes  # every coaxial unit yaws by splitting its duties
    for u, note in zip(vehicle.units, notes):
        assert note.startswith(f"unit {u.name}: ") and "never split its duties" in note
        # the count is that of the duties the run recorded, recomputed here
        x = np.column_stack([tr.duty[:, list(u.spec.motors)], tr.voltage])
        assert f"in {int(u.model.extrapolated(x[:, :2], x[:, 2]).sum())} of {tr.steps}" in note


def test_hover_needs_thrust_to_weight_of_one(tmp_path):
    """A vehicle whose thrust is below its weight cannot hover (it said so at 0.59)."""
    import yaml

    from rotortune.airframe.vehicle import bundled_vehicle_path

    doc = yaml.safe_load(bundled_vehicle_path("falcon-v5").read_text(encoding="utf-8"))
    src = bundled_vehicle_path("falcon-v5").parent
    for unit in doc["units"]:
        unit["model"] = str((src / unit["model"]).resolve())
    full = operating_point(load_vehicle(bundled_vehicle_path("falcon-v5")),
                           doc["battery"]["voltage_full_v"])
    doc["mass_kg"] = 1.05 * full.max_thrust_n / G0  # 5 % heavier than the thrust
    path = tmp_path / "heavy.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    heavy = load_vehicle(path)
    p = operating_point(heavy, doc["battery"]["voltage_full_v"])
    assert p.thrust_to_weight == pytest.approx(1 / 1.05, rel=1e-6)
    assert not p.can_hover
    from rotortune.airframe.effectiveness import summarize

    s = summarize(heavy)
    assert s.to_dict()["battery_full"]["can_hover"] is False
    assert any("thrust-to-weight 0.95): its thrust is below the weight" in w
               for w in s.warnings), s.warnings
