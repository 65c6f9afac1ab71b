"""Preset signals against hand-computed values; scenarios from YAML to SI references."""
from __future__ import annotations

import doctest
import textwrap

import numpy as np
import pytest

from rotortune.core.errors import InputError
from rotortune.sim import signals
from rotortune.sim.signals import (
    _ANGLE_KINDS,
    _METRE_KINDS,
    PRESETS,
    Scenario,
    builtin_scenarios,
    chirp,
    doublet,
    load_scenario,
    prbs,
    ramp,
    sine,
    square,
    staircase,
    step,
    table,
)

BELOW = -np.inf  # np.nextafter(x, BELOW): the largest float below x


def just_before(x: float) -> float:
    return float(np.nextafter(x, BELOW))


# --- preset signals ------------------------------------------------------------------------

def test_step_switches_at_t0_from_initial_by_amplitude():
    t = np.array([0.0, just_before(0.5), 0.5, 3.0])
    np.testing.assert_array_equal(step(t, t0_s=0.5, amplitude=2.0, initial=-1.0),
                                  [-1.0, -1.0, 1.0, 1.0])
    np.testing.assert_array_equal(step(np.array([0.0, 1.0])), [1.0, 1.0])  # defaults


def test_staircase_levels_hold_their_interval_and_the_last_is_held():
    t = np.array([0.0, just_before(0.5), 0.5, 0.7, 0.75, 0.9, just_before(1.0), 1.0, 9.0])
    np.testing.assert_array_equal(staircase(t, levels=[1.0, 2.0, 3.0], step_s=0.25, t0_s=0.5),
                                  [0, 0, 1, 1, 2, 2, 2, 3, 3])


def test_intervals_switch_exactly_at_their_float_edges():
    # floor((t - t0) / w) alone lands one interval early on some edges (0.3 / 0.1 < 3)
    t0, w, k = 0.3, 0.1, np.arange(1, 2000)
    edges = t0 + k * w
    levels = np.arange(2000.0)
    np.testing.assert_array_equal(staircase(edges, levels=levels, step_s=w, t0_s=t0), k)
    np.testing.assert_array_equal(
        staircase(np.nextafter(edges, BELOW), levels=levels, step_s=w, t0_s=t0), k - 1)


def test_doublet_exact_either_side_of_each_switching_instant():
    t0, w, a = 0.5, 0.3, 8.0
    switch = [t0, t0 + w, t0 + 2 * w]
    t = np.array([0.0] + [x for s in switch for x in (just_before(s), s)] + [5.0])
    np.testing.assert_array_equal(doublet(t, t0_s=t0, amplitude=a, width_s=w),
                                  [0, 0, a, a, -a, -a, 0, 0])


def test_square_starts_high_about_its_offset_and_is_zero_before():
    t = np.array([0.0, 0.5, 0.75, just_before(1.0), 1.0, 1.25, 1.5, 2.0, 2.6])
    np.testing.assert_array_equal(square(t, amplitude=2.0, period_s=1.0, t0_s=0.5, offset=1.0),
                                  [0, 3, 3, 3, -1, -1, 3, -1, 3])


def test_ramp_is_linear_between_its_ends_and_held_after():
    t = np.array([0.0, 1.0, 1.5, 2.0, 2.5, 3.0, 10.0])
    np.testing.assert_allclose(ramp(t, t0_s=1.0, t1_s=3.0, amplitude=-4.0),
                               [0, 0, -1, -2, -3, -4, -4], rtol=0, atol=1e-15)


def test_sine_from_t0_with_phase():
    t = np.array([0.0, 0.2, 0.2 + 1 / 16, 0.2 + 1 / 8, 0.2 + 1 / 4])  # 1 Hz: quarter periods
    y = sine(t, amplitude=3.0, frequency_hz=2.0, t0_s=0.2, phase_rad=np.pi / 2)
    np.testing.assert_allclose(y, [0, 3, 3 / np.sqrt(2), 0, -3], atol=1e-12)
    assert sine(np.array([0.19]), amplitude=3.0, frequency_hz=2.0, t0_s=0.2)[0] == 0


@pytest.mark.parametrize("method", ["linear", "logarithmic"])
def test_chirp_matches_the_closed_form_sweep(method):
    a, f0, f1, t0, t1 = 2.0, 0.5, 8.0, 1.0, 5.0
    t = np.linspace(0.0, 6.0, 6001)
    tau, big_t = t - t0, t1 - t0
    if method == "linear":
        phase = 2 * np.pi * (f0 * tau + (f1 - f0) * tau ** 2 / (2 * big_t))
    else:
        k = f1 / f0
        phase = 2 * np.pi * f0 * big_t / np.log(k) * (k ** (tau / big_t) - 1)
    want = np.where((t >= t0) & (t <= t1), a * np.sin(phase), 0.0)
    got = chirp(t, amplitude=a, f0_hz=f0, f1_hz=f1, t0_s=t0, t1_s=t1, method=method)
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_linear_chirp_instantaneous_frequency_from_zero_crossings():
    f0, f1, t0, t1 = 1.0, 10.0, 0.5, 4.5
    t = np.linspace(t0, t1, 400_001)
    y = chirp(t, amplitude=1.0, f0_hz=f0, f1_hz=f1, t0_s=t0, t1_s=t1)
    i = np.flatnonzero(np.signbit(y[1:]) != np.signbit(y[:-1]))[1:]  # skip the start at 0
    crossings = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    mid = (crossings[1:] + crossings[:-1]) / 2
    freq = 1 / (2 * np.diff(crossings))  # two zero crossings per period
    np.testing.assert_allclose(freq, f0 + (f1 - f0) * (mid - t0) / (t1 - t0), rtol=2e-3)
    assert len(crossings) == pytest.approx(2 * (f0 + f1) / 2 * (t1 - t0), abs=2)


@pytest.mark.parametrize("order", [4, 7])
def test_prbs_is_a_maximum_length_sequence_of_plus_minus_amplitude(order):
    a, bit, t0 = 1.5, 0.02, 0.1
    n = 2 ** order - 1
    centres = t0 + (np.arange(3 * n) + 0.5) * bit
    y = prbs(centres, amplitude=a, bit_s=bit, t0_s=t0, order=order)
    assert set(np.unique(y)) == {-a, a}
    np.testing.assert_array_equal(y[:n], y[n:2 * n])  # period 2^order - 1 bits
    one = y[:n] > 0
    assert one.sum() - (~one).sum() == 1  # balanced: one more +a than -a
    # every non-zero register state (window of `order` bits) occurs once per period
    windows = {tuple(np.roll(one, -s)[:order]) for s in range(n)}
    assert len(windows) == n and (False,) * order not in windows
    # each bit is held bit_s, and nothing happens before t0
    edges = t0 + np.arange(n) * bit
    np.testing.assert_array_equal(prbs(edges, amplitude=a, bit_s=bit, t0_s=t0, order=order),
                                  y[:n])
    assert prbs(np.array([0.0, just_before(t0)]), amplitude=a, bit_s=bit, t0_s=t0).tolist() \
        == [0, 0]


def test_prbs_seeds_shift_the_same_sequence():
    centres = (np.arange(127) + 0.5) * 0.1
    y0 = prbs(centres, amplitude=1.0, bit_s=0.1, seed=0)
    y5 = prbs(centres, amplitude=1.0, bit_s=0.1, seed=5)
    assert not np.array_equal(y0, y5)
    assert any(np.array_equal(np.roll(y0, s), y5) for s in range(127))
    np.testing.assert_array_equal(y0, prbs(centres, amplitude=1.0, bit_s=0.1, seed=0))


def test_table_interpolates_and_holds_its_ends():
    t = np.array([-1.0, 0.0, 0.5, 1.0, 2.0, 3.0, 9.0])
    np.testing.assert_allclose(table(t, times_s=[0.0, 1.0, 3.0], values=[2.0, 4.0, 0.0]),
                               [2, 2, 3, 4, 2, 0, 0])


@pytest.mark.parametrize("times", [[0.0, 2.0, 1.0], [0.0, 1.0, 1.0]])
def test_table_times_must_increase(times):
    with pytest.raises(InputError, match="strictly increasing") as info:
        table(np.zeros(1), times_s=times, values=[0.0, 1.0, 2.0])
    assert info.value.field == "times_s"


@pytest.mark.parametrize("call, field", [
    (lambda t: doublet(t, t0_s=0, amplitude=1, width_s=0), "width_s"),
    (lambda t: staircase(t, levels=[], step_s=1), "levels"),
    (lambda t: square(t, amplitude=1, period_s=-1), "period_s"),
    (lambda t: ramp(t, t0_s=2, t1_s=2, amplitude=1), "t1_s"),
    (lambda t: chirp(t, amplitude=1, f0_hz=0, f1_hz=1, t0_s=0, t1_s=1,
                     method="logarithmic"), "f0_hz"),
    (lambda t: chirp(t, amplitude=1, f0_hz=1, f1_hz=2, t0_s=0, t1_s=1, method="cubic"),
     "method"),
    (lambda t: prbs(t, amplitude=1, bit_s=0.1, order=1), "order"),
    (lambda t: prbs(t, amplitude=1, bit_s=0.1, seed=-1), "seed"),
    (lambda t: table(t, times_s=[0, 1], values=[0]), "values"),
])
def test_functions_reject_ill_defined_parameters(call, field):
    with pytest.raises(InputError) as info:
        call(np.zeros(3))
    assert info.value.field == field


def test_presets_are_the_signal_types_and_the_docstring_examples_run():
    assert list(PRESETS) == ["step", "staircase", "doublet", "square", "ramp", "sine", "chirp",
                             "prbs", "table"]
    assert list(_ANGLE_KINDS) == list(PRESETS) == list(_METRE_KINDS)
    result = doctest.testmod(signals, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


# --- scenarios -----------------------------------------------------------------------------

def write(tmp_path, text: str):
    path = tmp_path / "scenario.yaml"
    path.write_text(textwrap.dedent(text).lstrip(), encoding="utf-8")
    return path


def test_yaml_round_trip_gives_si_references(tmp_path):
    path = write(tmp_path, """
        name: mixed
        description: one of each unit
        duration_s: 3.0
        plant: full
        signals:
          roll: {type: staircase, levels_deg: [5, -7.5, 12], step_s: 0.5, t0_s: 0.25}
          pitch: {type: table, times_s: [0, 1, 2.5], values_deg: [0, 3, -4]}
          altitude: {type: square, amplitude_m: 0.5, period_s: 1.0, offset_m: 1.0}
        """)
    s = load_scenario(path)
    assert (s.name, s.duration_s, s.plant, s.axis) == ("mixed", 3.0, "full", None)
    assert s.description == "one of each unit" and set(s.signals) == {"roll", "pitch", "altitude"}
    t = s.time(200)
    ref = s.reference(t)
    assert list(ref) == ["roll_rad", "pitch_rad", "yaw_rad", "altitude_m"]
    np.testing.assert_array_equal(
        ref["roll_rad"], np.deg2rad(staircase(t, levels=[5, -7.5, 12], step_s=0.5, t0_s=0.25)))
    np.testing.assert_array_equal(
        ref["pitch_rad"], np.deg2rad(table(t, times_s=[0, 1, 2.5], values=[0, 3, -4])))
    np.testing.assert_array_equal(ref["yaw_rad"], np.zeros_like(t))
    np.testing.assert_array_equal(ref["altitude_m"],
                                  square(t, amplitude=0.5, period_s=1.0, offset=1.0))
    # hand values: roll 12 deg from 1.25 s; altitude 1.5 m for the first half period, then 0.5
    i = np.searchsorted(t, 1.25)
    assert ref["roll_rad"][i] == np.deg2rad(12.0) and ref["roll_rad"][i - 1] == np.deg2rad(-7.5)
    assert ref["altitude_m"][[0, 99, 100, 199, 200]].tolist() == [1.5, 1.5, 0.5, 0.5, 1.5]
    assert ref["pitch_rad"][100] == pytest.approx(np.deg2rad(1.5))  # t = 0.5 s


def test_altitude_step_is_positive_up_in_metres():
    s = load_scenario("climb-step")
    ref = s.reference(np.array([0.0, just_before(0.5), 0.5, 5.9]))
    np.testing.assert_array_equal(ref["altitude_m"], [0, 0, 1, 1])
    for key in ("roll_rad", "pitch_rad", "yaw_rad"):
        np.testing.assert_array_equal(ref[key], np.zeros(4))


@pytest.mark.parametrize("duration, rate", [(4.0, 400.0), (0.1, 333.0), (12.0, 250.0),
                                            (3.3, 1000.0)])
def test_time_is_index_over_rate_exactly(duration, rate):
    s = Scenario.from_dict({"name": "t", "duration_s": duration, "signals": {}})
    t = s.time(rate)
    n = round(duration * rate)
    assert len(t) == n
    np.testing.assert_array_equal(t, np.arange(n) / rate)


def test_time_rejects_a_bad_rate():
    s = load_scenario("roll-step")
    for rate in (0.0, -400.0, np.nan):
        with pytest.raises(InputError, match="loop rate"):
            s.time(rate)


def test_builtins_all_load_under_their_own_names():
    names = builtin_scenarios()
    assert names == sorted(["roll-step", "pitch-doublet", "yaw-step", "climb-step",
                            "full-manoeuvre"])
    for name in names:
        s = load_scenario(name)
        assert s.name == name and s.description
        ref = s.reference(s.time(400))
        assert all(np.all(np.isfinite(v)) for v in ref.values())


@pytest.mark.parametrize("name, plant, axis, channel, t0, value, duration", [
    ("roll-step", "axis", "roll", "roll_rad", 0.5, np.deg2rad(10.0), 4.0),
    ("pitch-doublet", "axis", "pitch", "pitch_rad", 0.5, np.deg2rad(8.0), 4.0),
    ("yaw-step", "axis", "yaw", "yaw_rad", 0.5, np.deg2rad(30.0), 5.0),
    ("climb-step", "axis", "vertical", "altitude_m", 0.5, 1.0, 6.0),
])
def test_axis_builtins_say_what_they_do(name, plant, axis, channel, t0, value, duration):
    s = load_scenario(name)
    assert (s.plant, s.axis, s.duration_s) == (plant, axis, duration)
    ref = s.reference(np.array([just_before(t0), t0]))[channel]
    np.testing.assert_array_equal(ref, [0.0, value])
    if name == "pitch-doublet":
        ref = s.reference(np.array([just_before(1.5), 1.5, just_before(2.5), 2.5]))[channel]
        np.testing.assert_array_equal(ref, [value, -value, -value, 0.0])


def test_full_manoeuvre_schedule():
    s = load_scenario("full-manoeuvre")
    assert (s.plant, s.axis, s.duration_s) == ("full", None, 12.0)
    t = np.array([0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5, 9.5, 11.9])
    ref = s.reference(t)
    d10, d20 = np.deg2rad(10.0), np.deg2rad(20.0)
    np.testing.assert_array_equal(ref["roll_rad"], [0, d10, -d10, 0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(ref["pitch_rad"], [0, 0, 0, 0, d10, -d10, 0, 0, 0, 0])
    np.testing.assert_array_equal(ref["yaw_rad"], [0, 0, 0, 0, 0, 0, 0, d20, d20, d20])
    np.testing.assert_array_equal(ref["altitude_m"], [0, 0, 0, 0, 0, 0, 0, 0, 1, 1])


def test_scenario_is_frozen():
    s = load_scenario("roll-step")
    with pytest.raises(AttributeError):
        s.duration_s = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        s.signals["pitch"] = s.signals["roll"]  # type: ignore[index]


# --- errors located by file, field and line ------------------------------------------------

HEAD = """\
name: broken
duration_s: 4.0
signals:
"""


@pytest.mark.parametrize("body, field, line, words", [
    ("  roll:\n    type: step\n    amplitude_m: 10\n", "signals.roll.amplitude_m", 6,
     "amplitude_deg"),
    ("  roll:\n    type: step\n    t0_s: 0.5\n", "signals.roll.amplitude_deg", 4, "missing"),
    ("  roll:\n    type: stepp\n    amplitude_deg: 1\n", "signals.roll.type", 5,
     "step, staircase, doublet, square, ramp, sine, chirp, prbs, table"),
    ("  roll:\n    amplitude_deg: 1\n", "signals.roll.type", 4, "needs a type"),
    ("  thrust:\n    type: step\n", "signals.thrust", 4, "roll, pitch, yaw, altitude"),
    ("  roll:\n    type: step\n    amplitude_deg: 1\n    t0_s: -0.5\n", "signals.roll.t0_s", 7,
     "greater than or equal to 0"),
    ("  pitch:\n    type: table\n    times_s: [0, -1]\n    values_deg: [0, 1]\n",
     "signals.pitch.times_s[1]", 6, "greater than or equal to 0"),
    ("  yaw:\n    type: table\n    times_s: [0, 2, 1]\n    values_deg: [0, 1, 2]\n",
     "signals.yaw.times_s", 6, "strictly increasing"),
    ("  yaw:\n    type: ramp\n    t0_s: 2\n    t1_s: 1\n    amplitude_deg: 5\n",
     "signals.yaw.t1_s", 7, "later than t0_s"),
    ("  altitude:\n    type: doublet\n    t0_s: 1\n    amplitude_m: 1\n    width_s: 0\n",
     "signals.altitude.width_s", 8, "greater than 0"),
    ("  altitude:\n    type: prbs\n    amplitude_m: 1\n    bit_s: 0.1\n    order: 40\n",
     "signals.altitude.order", 8, "less than or equal to 20"),
    ("  roll:\n    type: step\n    amplitude_deg: .nan\n", "signals.roll.amplitude_deg", 6,
     "finite"),
    ("  roll: 3\n", "signals.roll", 4, "mapping"),
])
def test_errors_name_file_field_and_line(tmp_path, body, field, line, words):
    path = write(tmp_path, HEAD + body)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    err = info.value
    assert (err.field, err.line, err.file) == (field, line, str(path))
    assert words in err.message
    assert f"{path}:{line}" in str(err) and field in str(err)


@pytest.mark.parametrize("top, field, line, words", [
    ("name: x\nduration_s: 0\nsignals: {}\n", "duration_s", 2, "greater than 0"),
    ("name: x\nduration_s: 3601\nsignals: {}\n", "duration_s", 2, "less than or equal to 3600"),
    ("name: x\nduration_s: 4\nplant: axis\nsignals: {}\n", "axis", 1, "needs its axis"),
    ("name: x\nduration_s: 4\nplant: bench\nsignals: {}\n", "plant", 3, "'axis', 'stand'"),
    ("name: x\nduration_s: 4\nplant: axis\naxis: roll\nsignals:\n"
     "  pitch: {type: step, amplitude_deg: 1}\n", "signals", 5, "needs a signal on 'roll'"),
    ("name: x\nduration_s: 4\nplant: axis\naxis: roll\nsignals:\n"
     "  roll: {type: step, amplitude_deg: 1}\n  yaw: {type: step, amplitude_deg: 1}\n",
     "signals.yaw", 7, "would be ignored"),
    ("name: x\nduration_s: 4\nsignal: {}\n", "signal", 3, "unknown field"),
])
def test_scenario_level_errors(tmp_path, top, field, line, words):
    path = write(tmp_path, top)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert (info.value.field, info.value.line) == (field, line)
    assert words in info.value.message


def test_unknown_builtin_lists_the_builtins():
    with pytest.raises(InputError) as info:
        load_scenario("roll-doublet")
    for name in builtin_scenarios():
        assert name in str(info.value)


def test_invalid_yaml_and_non_mapping_are_located(tmp_path):
    with pytest.raises(InputError, match="not valid YAML") as info:
        load_scenario(write(tmp_path, "name: x\nsignals: {roll: [\n"))
    assert info.value.line is not None
    with pytest.raises(InputError, match="mapping"):
        load_scenario(write(tmp_path, "- just a list\n"))


def test_from_dict_names_the_field_without_a_file():
    with pytest.raises(InputError) as info:
        Scenario.from_dict({"name": "x", "duration_s": 1,
                            "signals": {"roll": {"type": "sine", "amplitude_deg": 1,
                                                 "frequency_hz": 0}}})
    assert info.value.field == "signals.roll.frequency_hz" and info.value.file is None
