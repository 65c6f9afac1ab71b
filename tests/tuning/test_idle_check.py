"""The tuning's idle check against the kernel's own trajectories (`sim.run.simulate`).

Kruk's vehicle-file cascade on the full manoeuvre takes motors to their idle (the mixer gives
way, test_idle.py); PX4's stock gains keep every motor clear. The check must find the same
motors at idle, for as long at a stretch, as a plain simulation does, fail exactly when a
stretch is longer than its limit, and, over the robust set, find no headroom larger than the
nominal run's (the nominal run is one of its variations). Each motor is counted at the floor
its structure's output path applies, computed here by hand: the cascade's idle duty, PX4's
output minimum of each motor (PWM_MAIN_MINn at its idle), ArduPilot's one MOT_SPIN_MIN
(the idle where it is lower: below it the rotor stops).
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.sim.run import simulate
from rotortune.tuning.procedure import IDLE_HOLD_S, idle_check


@pytest.fixture(scope="module")
def kruk():
    return load_vehicle("kruk")


def _stretches(at: np.ndarray) -> list[int]:
    """Lengths of the runs of True in a 1-D boolean array, counted one sample at a time."""
    out, n = [], 0
    for flag in at:
        if flag:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out + ([n] if n else [])


def _idle_at(kruk, idle: float | None, tmp_path):
    """Kruk, or a copy whose every motor idles at `idle`."""
    if idle is None:
        return kruk
    from cases import bundled_copy

    return load_vehicle(bundled_copy("kruk", tmp_path / "kruk-idle.yaml",
                                     lambda u: u.update(idle_duty=idle)))


@pytest.mark.parametrize("idle", [None, 0.35])
def test_motors_at_idle_and_how_long_are_those_a_simulation_shows(kruk, idle, tmp_path):
    """The vehicle-file cascade on the full manoeuvre: the motors the check finds at their
    idle, and the longest stretch there, are those of a plain simulation (counted here
    sample by sample); the check fails exactly when a stretch exceeds `IDLE_HOLD_S`. With
    Kruk's own idles the stretches are short (passed, the touches named); with every idle
    at 0.35 the coaxial motors are held for longer (failed)."""
    v = _idle_at(kruk, idle, tmp_path)
    g = gains_vector(v.spec.controller, v)
    check = idle_check(v, g, "nominal", noise_inflation=1.0)
    tr = simulate(v, "full-manoeuvre", v.spec.controller, seed=0)
    dt = 1.0 / v.spec.loop_rate_hz
    longest = np.array([max(_stretches(tr.duty[:, m] <= v.idle_duty[m] + 1e-9), default=0)
                        for m in range(v.n_motors)]) * dt
    got = np.array([m["longest_at_idle_s"] for m in check["motors"]])
    assert (got > 0).tolist() == (longest > 0).tolist() and (longest > 0).any()
    assert got == pytest.approx(longest, abs=0.02)  # the same run but for the noise draws
    assert check["ok"] is bool(got.max() <= IDLE_HOLD_S + 1e-12)
    assert check["ok"] is (idle is None)
    first = int(np.argmax(got > 0))
    unit = check["motors"][first]["unit"]
    verb = "at" if check["ok"] else "held at"
    assert f"motor {first} ({unit}) {verb} its idle" in check["detail"]


def test_stock_px4_gains_keep_every_motor_clear_and_the_headroom_is_the_runs(kruk):
    stock = Controller(structure="px4")
    g = gains_vector(stock, kruk)
    nominal = idle_check(kruk, g, "nominal", noise_inflation=1.0)
    tr = simulate(kruk, "full-manoeuvre", stock, seed=0, options=SimOptions())
    headroom = tr.duty.min(axis=0) - kruk.idle_duty
    assert nominal["ok"] is True and "every motor above its idle" in nominal["detail"]
    got = np.array([m["headroom"] for m in nominal["motors"]])
    assert got == pytest.approx(headroom, abs=0.02)  # noise draws differ, nothing else
    robust = idle_check(kruk, g)  # the cautious set holds the nominal run: no more headroom
    assert all(r["headroom"] <= n["headroom"] + 0.02
               for r, n in zip(robust["motors"], nominal["motors"]))
    assert {m["corner"] for m in robust["motors"]} - {"nominal"}  # other corners go lower


# ------------------------------------------- the floor each structure's output path applies
def _rate_gains(structure: str, factor: float, yaw: float, **params) -> Controller:
    """The firmware's default rate-loop P, I, D times `factor` (yaw times `yaw`): gains
    that drive motors to their floor on the full manoeuvre."""
    from rotortune.core.firmware_params import defaults

    d = defaults(structure)
    for axis, ap in (("ROLL", "RLL"), ("PITCH", "PIT"), ("YAW", "YAW")):
        for x in "PID":
            name = f"ATC_RAT_{ap}_{x}" if structure == "ardupilot" else f"MC_{axis}RATE_{x}"
            params[name] = d[name] * (yaw if axis == "YAW" else factor)
    return Controller(structure=structure, params=params)


def _trace_counts(v, g, floor):
    """The duties the check's own runs give (the nominal variation, noise x1), counted by
    hand against `floor` (per motor): lowest duty, share and longest stretch at it (s)."""
    from rotortune.tuning.procedure import StageEvaluator, merged_stage
    from rotortune.tuning.robust import vehicle_robust_set

    ev = StageEvaluator(v, merged_stage(g, 1.0), g, vehicle_robust_set(v, "nominal"), seed=0)
    (d,) = ev.duties(g)
    at = d <= np.asarray(floor) + 1e-9
    longest = np.array([max(_stretches(at[:, m]), default=0) for m in range(v.n_motors)])
    return d.min(axis=0), at.mean(axis=0), longest * ev.dt


def test_ardupilot_holds_every_motor_at_the_one_mot_spin_min_above_its_idle(kruk, monkeypatch):
    """ArduPilot has one MOT_SPIN_MIN for every motor: with MOT_SPIN_MIN 0.3 above every
    idle of Kruk (0.13 single, 0.155 / 0.28 coaxial) the floor of each motor is 0.3, the
    thrust curve's duty at zero thrust: spin_min + (spin_max - spin_min) r, r = ((e - 1) +
    sqrt((1 - e)^2 + 4 e lift_max t)) / (2 e) / batt = 0 at t = 0 for any expo and battery.
    Rate gains x3 drive motors there: the check counts them at 0.3, never at their idle
    (their lowest duty is 0.3, above it), as a hand count of its runs does; held longer than
    the hold limit they fail the check, named with their floor."""
    from rotortune.control.layout import F0, F_CURVE, F_SPIN_MAX, F_SPIN_MIN
    from rotortune.tuning import procedure

    g = gains_vector(_rate_gains("ardupilot", 3.0, 1.0, MOT_SPIN_MIN=0.3), kruk)
    e, lo, hi = g[F0 + F_CURVE], g[F0 + F_SPIN_MIN], g[F0 + F_SPIN_MAX]
    assert 0 < e < 1 and lo == 0.3 and hi == 0.95
    for batt, lift in ((1.0, 1.0), (0.8, 0.8 * (1 - e) + e * 0.64)):
        r = ((e - 1) + np.sqrt((1 - e) ** 2 + 4 * e * lift * 0.0)) / (2 * e) / batt
        assert lo + (hi - lo) * r == pytest.approx(0.3, abs=1e-12)
    check = idle_check(kruk, g, "nominal", noise_inflation=1.0)
    low, share, longest = _trace_counts(kruk, g, np.full(kruk.n_motors, 0.3))
    for m, x in enumerate(check["motors"]):
        assert x["floor_duty"] == pytest.approx(0.3, abs=1e-12) == x["structure_floor_duty"]
        assert x["floor_source"] == "MOT_SPIN_MIN 0.3"
        assert x["idle_duty"] == kruk.idle_duty[m] < 0.3
        assert x["lowest_duty"] == low[m] and x["headroom"] == pytest.approx(low[m] - 0.3)
        assert x["longest_at_idle_s"] == pytest.approx(longest[m], abs=1e-12)
        assert x["at_idle_share"] == pytest.approx(share[m], abs=1e-12)
    singles = [m for u in kruk.units if u.kind == "single" for m in u.spec.motors]
    floored = [m for m in singles if longest[m] > 0]
    assert floored and np.allclose(low[floored], 0.3, atol=1e-9)  # the kernel's floor
    _, old_share, _ = _trace_counts(kruk, g, kruk.idle_duty)  # what the idle alone counts
    assert np.all(low > kruk.idle_duty + 0.01) and not old_share.any()
    assert check["ok"] and "at its floor 0.300 (MOT_SPIN_MIN 0.3)" in check["detail"]
    monkeypatch.setattr(procedure, "IDLE_HOLD_S", 0.5 * float(longest[floored].max()))
    held = idle_check(kruk, g, "nominal", noise_inflation=1.0)
    m = floored[int(np.argmax(longest[floored]))]
    assert not held["ok"]
    assert (f"motor {m} ({held['motors'][m]['unit']}) held at its floor 0.300 (MOT_SPIN_MIN "
            "0.3)") in held["detail"]


def test_a_mot_spin_min_below_a_motors_idle_counts_from_the_idle(kruk):
    """MOT_SPIN_MIN 0.2 given, under the coaxial lower motors' idle 0.28: ArduPilot commands
    them down to 0.2, where their rotors stop; the check counts them from their idle (every
    duty at or below 0.28) and says why, the motors that idle lower from 0.2."""
    g = gains_vector(_rate_gains("ardupilot", 3.0, 1.0, MOT_SPIN_MIN=0.2), kruk)
    check = idle_check(kruk, g, "nominal", noise_inflation=1.0)
    want = np.maximum(0.2, kruk.idle_duty)
    low, share, longest = _trace_counts(kruk, g, want)
    for m, x in enumerate(check["motors"]):
        assert x["structure_floor_duty"] == pytest.approx(0.2, abs=1e-12)
        assert x["floor_duty"] == pytest.approx(want[m], abs=1e-12)
        lower = kruk.idle_duty[m] > 0.2
        assert x["floor_source"] == ("idle_duty (above MOT_SPIN_MIN 0.2)" if lower
                                     else "MOT_SPIN_MIN 0.2")
        assert x["longest_at_idle_s"] == pytest.approx(longest[m], abs=1e-12)
        assert x["at_idle_share"] == pytest.approx(share[m], abs=1e-12)
    below = np.flatnonzero(low < kruk.idle_duty - 0.01)  # commanded under its idle
    assert below.size and np.allclose(low[below], 0.2, atol=1e-9)
    assert (longest[below] > 0).all() and check["motors"][below[0]]["headroom"] < -0.01


def test_px4_floors_each_motor_at_its_own_output_minimum(kruk):
    """PX4's output n ranges from PWM_MAIN_MINn, at motor n-1's idle: duty = idle + (1 - idle)
    u, the idle itself at command 0, each motor its own (Kruk: 0.13 single, 0.155 / 0.28
    coaxial upper / lower). The exported PWM_MAIN_MINn is that duty rounded up to the next
    microsecond of the 1000-2000 us range. Rate gains x3 (yaw x6) drive motors of every
    idle there; the check counts each at its own minimum, as a hand count of its runs does
    (one floor for all, the highest idle, would count the single motors far longer)."""
    from rotortune.firmware.derive import derive

    g = gains_vector(_rate_gains("px4", 3.0, 6.0), kruk)
    check = idle_check(kruk, g, "nominal", noise_inflation=1.0)
    pwm = derive(kruk, "px4").params
    low, share, longest = _trace_counts(kruk, g, kruk.idle_duty)
    for m, x in enumerate(check["motors"]):
        idle = kruk.idle_duty[m]
        assert x["floor_duty"] == x["structure_floor_duty"] == idle + (1 - idle) * 0.0
        assert x["floor_source"] == f"PWM_MAIN_MIN{m + 1}"
        exported = (pwm[f"PWM_MAIN_MIN{m + 1}"] - 1000) / 1000
        assert 0 <= exported - idle < 1e-3
        assert x["longest_at_idle_s"] == pytest.approx(longest[m], abs=1e-12)
        assert x["at_idle_share"] == pytest.approx(share[m], abs=1e-12)
    at = longest > 0
    assert {0.13, 0.28} <= {round(float(x), 3) for x in kruk.idle_duty[at]}
    assert np.allclose(low[at], kruk.idle_duty[at], atol=1e-9)  # the kernel's floor
    _, one_share, _ = _trace_counts(kruk, g, np.full(kruk.n_motors, kruk.idle_duty.max()))
    assert one_share.sum() > 2 * share.sum()


def test_the_cascade_floors_each_motor_at_its_idle_duty(kruk):
    check = idle_check(kruk, gains_vector(kruk.spec.controller, kruk), "nominal",
                       noise_inflation=1.0)
    assert [x["floor_source"] for x in check["motors"]] == ["idle_duty"] * kruk.n_motors
    assert [x["floor_duty"] for x in check["motors"]] == kruk.idle_duty.tolist()
