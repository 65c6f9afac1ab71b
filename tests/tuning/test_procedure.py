"""The whole procedure on both reference vehicles, the gains file and manual overrides."""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.errors import InputError
from rotortune.tuning.output import apply_overrides, summary, write_gains, write_report
from rotortune.tuning.procedure import tune


@pytest.fixture(scope="module", params=["kruk", "falcon-v5"])
def tuned(request):
    v = load_vehicle(request.param)
    return v, tune(v, stages="all", budget=4, seed=0)


@pytest.mark.slow  # the fixture tunes both vehicles, every stage (~60 s)
def test_tuned_gains_are_stable_everywhere_and_beat_the_defaults(tuned):
    vehicle, result = tuned
    assert len(result.robust) == 13  # ten corners and three over the rotors' momentum
    assert result.robust_ranges["rotor_scale"] == [0.342, 1.155]
    assert all(s.stable_everywhere for s in result.stages)
    assert all(s.cost <= s.cost_start for s in result.stages)  # a stage never makes it worse
    merged = next(c for c in result.comparison if c["stage"] == "merged")
    # the result against the vehicle file's gains on the merged run (the tuning's objective)
    assert merged["worst_cost_tuned"] < merged["worst_cost_start"]
    assert set(merged["ise_tuned"]) == {"roll", "pitch", "yaw", "vertical"}
    # the acceptance check: on every stage's run, the merged full manoeuvre included, the
    # tuned gains are stable on every variation and track better than the vehicle file's
    # on every axis (nominal ISE: the tracking constraint; yaw included)
    # A loop whose starting gains miss the margins may trade tracking for them (the tracking
    # constraint is lifted, `procedure._ise_limit`): with the rotors' reaction the vehicle
    # files' yaw rate loops cross over at 16-35 Hz, far short of their delay margin.
    from rotortune.tuning.procedure import all_margins

    missed = {lp for lp, m in all_margins(vehicle, result.start).items()
              if not (m["inner"]["ok"] and m["outer"]["ok"])}
    for c in result.comparison:
        assert c["stable_start"] and c["stable_tuned"], c["stage"]
        for axis in set(c["ise_tuned"]) - missed:
            assert c["ise_tuned"][axis] < c["ise_start"][axis], (c["stage"], axis)
        for axis in ("roll", "pitch", "vertical"):  # and, with room to spare, the worst case
            if axis in c["ise_tuned"]:
                assert c["worst_ise_tuned"][axis] < c["worst_ise_start"][axis], (c["stage"], axis)
    for loop, m in result.margins.items():
        assert m["inner"]["ok"] and m["outer"]["ok"], loop
    assert result.stand is not None and result.stand["stable"]


@pytest.mark.slow  # the fixture tunes both vehicles, every stage (~60 s)
def test_integrators_reject_the_disturbance_without_a_floor(tuned):
    """The rate runs end on a step torque (10 % of the authority) and nothing floors the
    integrators: they come out rejecting it, at I/P ratios of the order of PX4's default
    (1.33 1/s), not tuned to zero (at 5 % and 1.5 s of rejection Kruk's roll I/P went to
    0.002 in PX4's structure)."""
    from rotortune.tuning.output import integrator_ratios
    from rotortune.tuning.procedure import DISTURBANCE_SHARE, axis_stages

    vehicle, result = tuned
    ratios = integrator_ratios(result.gains, result.controller.structure)
    for loop in ("roll", "pitch"):
        assert ratios[loop]["i_over_p"] > 0.3, (loop, ratios[loop])
        stage = axis_stages(vehicle, loop, result.gains)[0]
        d = stage.scenario.disturbance
        assert d is not None and d.t0_s < stage.scenario.duration_s - 2.9
        assert getattr(d, f"{loop}_nm") > 0 and DISTURBANCE_SHARE == 0.10


@pytest.mark.slow  # the fixture tunes both vehicles, every stage (~60 s)
def test_gains_file_has_provenance_and_loads_as_a_controller(tuned, tmp_path):
    vehicle, result = tuned
    path = write_gains(result, vehicle, tmp_path / "gains.yaml", seed=0, budget=4,
                       robust="cautious")
    doc = yaml.safe_load(path.read_text())
    prov = doc["provenance"]
    assert (prov["vehicle"]["sha256"]
            and set(prov["models"]) == {u.spec.model for u in vehicle.units})
    assert prov["seed"] == 0 and len(prov["robust_set"]) == 13 and "margins" in prov
    from rotortune.control.gains import load_gains
    from rotortune.sim.run import simulate

    ctl = load_gains(path)
    assert ctl.roll.rate.p == pytest.approx(result.controller.roll.rate.p)
    assert simulate(vehicle, "full-manoeuvre", ctl).stable
    files = write_report(result, vehicle, tmp_path / "report")
    assert any(p.name == "cost-history.png" for p in files)
    for suffix in (".png", ".csv"):  # a figure and its trajectory per stage and the stand
        assert sum(p.name.startswith("stage-") and p.suffix == suffix
                   for p in files) == len(result.stages) + 1
    traces = json.loads((tmp_path / "report" / "tuning.json").read_text())["traces"]
    assert set(traces) == {st.name for st in result.stages} | {"stand"}
    rate = traces["roll.rate"]
    assert rate["inner_only"] and rate["axes"] == ["roll"] and rate["plant"] == "roll"
    assert (tmp_path / "report" / rate["csv"]).is_file()
    s = summary(result)
    assert set(s["loops"]) == {"roll", "pitch", "yaw", "vertical"}


def test_manual_overrides():
    base = load_vehicle("kruk").spec.controller
    ctl = apply_overrides(base, ["roll.rate.p=3.5", "vertical.velocity.i=6"])
    assert ctl.roll.rate.p == 3.5 and ctl.vertical.velocity.i == 6 and ctl.pitch == base.pitch
    for bad in ("roll.rate.q=1", "roll.velocity.p=1", "roll.rate.p=fast", "roll.rate.p=-1"):
        with pytest.raises(InputError):
            apply_overrides(base, [bad])


def test_budget_zero_scores_the_start():
    v = load_vehicle("falcon-v5")
    r = tune(v, stages="axis", loops=("pitch",), budget=0)
    assert [s.name for s in r.stages] == ["pitch.rate", "pitch.angle"]
    assert all(s.cost == s.cost_start for s in r.stages)
    np.testing.assert_array_equal(r.gains, r.start)


@pytest.mark.slow  # a whole tuning (~10 s): make test runs it, test-fast does not
def test_a_new_vehicle_without_gains_stand_or_lag(tmp_path):
    from cases import quad_x_doc, square_law_single, write_vehicle
    from rotortune.sim.run import simulate

    v = load_vehicle(write_vehicle(tmp_path, quad_x_doc(),
                                   {"single": square_law_single(30.0, 0.5)}))
    r = tune(v, budget=2)
    assert r.stand is None and len(r.stages) == 9
    assert all(s.stable_everywhere and s.cost < s.cost_start for s in r.stages)
    assert simulate(v, "full-manoeuvre", r.gains).stable


def test_merged_stage_counts_the_motor_noise_once():
    """The merged run scores four axes but has one set of motor commands: its noise term
    weighs as in an axis stage, once, not once per scored axis."""
    from rotortune.sim.costs import CostWeights
    from rotortune.tuning.procedure import StageEvaluator, merged_stage, starting_gains
    from rotortune.tuning.robust import robust_set

    v = load_vehicle("falcon-v5")
    g = starting_gains(v)
    stage = merged_stage(g)
    quiet, noisy = (StageEvaluator(v, stage, g, robust_set("nominal"),
                                   weights=CostWeights(command_noise=w)) for w in (0.0, 50.0))
    _, out = noisy.simulate(g[None])
    noise = out[3][0, 0] / (len(noisy.reference) * noisy.cv.n_motors)
    assert noise > 0
    assert noisy.cost_matrix(g[None])[0, 0] - quiet.cost_matrix(g[None])[0, 0] == \
        pytest.approx(50.0 * noise)


@pytest.mark.slow  # a whole tuning (~10 s): make test runs it, test-fast does not
def test_merged_refinement_recovers_margins_its_start_misses():
    """Starting gains whose rate loops miss PM >= 45 deg (as after calibrating a vehicle that
    turned out heavier and slower): the merged stage lowers those loops until they hold."""
    from rotortune.control.layout import G_D, G_P, N_GAIN
    from rotortune.dynamics.compile import gains_vector
    from rotortune.tuning.procedure import all_margins

    falcon = load_vehicle("falcon-v5")
    g = gains_vector(falcon.spec.controller)
    g[G_P] *= 2.5          # roll rate P
    g[G_D] *= 0.2
    assert not all_margins(falcon, g)["roll"]["inner"]["ok"]
    r = tune(falcon, stages="full", budget=1, seed=0, start=g)
    assert r.margins["roll"]["inner"]["ok"] and r.margins["roll"]["outer"]["ok"]
    assert r.gains[G_P] < g[G_P] and any("recover the margins" in n for n in r.notes)
    assert "roll" in r.stages[-1].margins_recovered  # said in tuning.json, with the cost
    assert r.gains[N_GAIN + G_P] == pytest.approx(g[N_GAIN + G_P], rel=0.5)  # pitch kept its own


def calibrated_kruk(folder):
    """Kruk as the demo's stand calibration finds it: inertia x1.19, motor lag 0.072 / 0.124 s
    (the nominal file: 0.06 / 0.09 s)."""
    from rotortune.pipeline.project import init_project

    path = init_project(folder / "kruk", "kruk") / "vehicle.yaml"
    text = path.read_text(encoding="utf-8")
    text = text.replace("inertia_kgm2: {xx: 0.31, yy: 0.37, zz: 0.60, xy: 0.0, xz: 0.010,",
                        "inertia_kgm2: {xx: 0.369, yy: 0.441, zz: 0.716, xy: 0.0, xz: 0.012,")
    text = text.replace("motor_lag: {rise_s: 0.06, fall_s: 0.09}",
                        "motor_lag: {rise_s: 0.0718, fall_s: 0.124}")
    assert "xx: 0.369" in text and "rise_s: 0.0718" in text
    path.write_text(text, encoding="utf-8")
    return load_vehicle(path)


def test_merged_refinement_lowers_an_outer_gain_the_firmware_range_clipped(tmp_path):
    """Kruk as the demo's stand calibration found it (inertia x1.19, motor lag 0.072 / 0.124
    s) with the PX4 gains its nominal tuning gave: the yaw angle loop (MC_YAW_P 4.97, its
    range's maximum 5) misses PM >= 45 deg. A merged search that scaled MC_YAW_P by 1.5
    flew the clipped 5; the recovery must lower the gain from there, not take the unchanged
    clipped value for one at its floor (and speed up the yaw rate loop instead)."""
    from rotortune.control.layout import G_OUTER, G_P, LOOPS, N_GAIN
    from rotortune.dynamics.compile import gains_vector
    from rotortune.tuning.procedure import _keep_margins, all_margins, merged_stage
    from rotortune.tuning.robust import robust_set

    # the set without the rotors' range: these gains lean on the rotors' reaction (yaw rate
    # I/P 18), and on light rotors nothing but a re-tune recovers them; the clip is the point
    perts = robust_set("cautious")
    slow = calibrated_kruk(tmp_path)
    params = {"MC_ROLL_P": 3.973, "MC_ROLLRATE_P": 0.1684, "MC_ROLLRATE_I": 0.1362,
              "MC_ROLLRATE_D": 0.005447, "MC_PITCH_P": 3.439, "MC_PITCHRATE_P": 0.1908,
              "MC_PITCHRATE_I": 0.1926, "MC_PITCHRATE_D": 0.00665, "MC_YAW_P": 4.970,
              "MC_YAWRATE_P": 0.2349, "MC_YAWRATE_I": 4.203, "MC_YAWRATE_D": 0.0,
              "MPC_Z_P": 1.5, "MPC_Z_VEL_P_ACC": 6.059, "MPC_Z_VEL_I_ACC": 1.970}
    from rotortune.airframe.vehicle import Controller

    base = gains_vector(Controller(structure="px4", params=params), slow)
    b = LOOPS.index("yaw") * N_GAIN
    assert not all_margins(slow, base, ("yaw",), robust=perts)["yaw"]["outer"]["ok"]
    stage = merged_stage(base, 1.2, slow)
    x0 = np.ones(8)
    x0[2 * LOOPS.index("yaw") + 1] = 1.5
    assert stage.to_gains(x0[None], base)[0][b + G_OUTER] == pytest.approx(5.0)  # clipped
    notes: list = []
    x, _ = _keep_margins(slow, stage, base, x0, notes, perts)
    g = stage.to_gains(x[None], base)[0]
    m = all_margins(slow, g, ("yaw",), robust=perts)["yaw"]
    assert m["inner"]["ok"] and m["outer"]["ok"], m
    assert g[b + G_OUTER] < base[b + G_OUTER]
    assert g[b + G_P] == pytest.approx(base[b + G_P], rel=0.05)  # the rate loop kept
    assert any("rescaled yaw" in n for n in notes)


def test_merged_refinement_lowers_the_loop_that_holds_a_motor_at_its_idle(tmp_path):
    """The calibrated Kruk with the ArduPilot gains the demo's re-tune gave before the idle
    step: on the full manoeuvre at 'heavy, sluggish, empty' the rear unit's lower motor is
    held at its idle for 145 ms (limit 100). The merged refinement must lower the loop whose
    demand does it (yaw: the coaxial units' differential) until no motor is held there,
    keeping every loop's margins."""
    from rotortune.airframe.vehicle import Controller
    from rotortune.control.layout import G_OUTER, G_P, LOOPS, N_GAIN
    from rotortune.dynamics.compile import gains_vector
    from rotortune.tuning.procedure import _keep_idle, all_margins, idle_check, merged_stage
    from rotortune.tuning.robust import vehicle_robust_set

    slow = calibrated_kruk(tmp_path)
    params = {"ATC_ANG_RLL_P": 3.010, "ATC_RAT_RLL_P": 0.1868, "ATC_RAT_RLL_I": 0.1567,
              "ATC_RAT_RLL_D": 0.006513, "ATC_ANG_PIT_P": 3.780, "ATC_RAT_PIT_P": 0.2834,
              "ATC_RAT_PIT_I": 0.2697, "ATC_RAT_PIT_D": 0.009358, "ATC_ANG_YAW_P": 5.881,
              "ATC_RAT_YAW_P": 1.1143, "ATC_RAT_YAW_I": 1.0, "ATC_RAT_YAW_D": 0.0,
              "PSC_VELZ_P": 8.0, "PSC_POSZ_P": 1.8268, "PSC_ACCZ_P": 0.4752,
              "PSC_ACCZ_I": 1.6957, "PSC_ACCZ_D": 0.0}
    base = gains_vector(Controller(structure="ardupilot", params=params), slow)
    perts = vehicle_robust_set(slow)
    before = idle_check(slow, base, perts)
    assert not before["ok"], before["detail"]
    notes: list = []
    stage = merged_stage(base, 1.2, slow)
    x = _keep_idle(slow, stage, base, np.ones(8), notes, perts, 0, 1.2)
    g = stage.to_gains(x[None], base)[0]
    after = idle_check(slow, g, perts)
    assert after["ok"], after["detail"]
    longest = [max(m["longest_at_idle_s"] for m in c["motors"]) for c in (before, after)]
    assert longest[1] < 0.1 <= longest[0]
    b = LOOPS.index("yaw") * N_GAIN
    assert g[b + G_P] < base[b + G_P] and g[b + G_OUTER] < base[b + G_OUTER]
    margins = all_margins(slow, g, robust=perts)
    was = all_margins(slow, base, robust=perts)
    for loop, m in margins.items():  # no loop lost a margin it had
        for part in ("inner", "outer"):
            assert m[part]["ok"] or not was[loop][part]["ok"], (loop, part)
    assert any("no motor is held at its idle" in n for n in notes)
