"""ArduPilot's harmonic notch (INS_HNTCH_*): the discrete design against the RBJ cookbook and
its documented depth, the kernel's gyro path against scipy's filtering of the same samples
(fixed and throttle-tracking centres), and the margins with the notch on against the kernel."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from cases import rate_loop_model_gap
from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.dynamics.kernel import ap_notch_coefficients, ap_notch_shape
from rotortune.tuning.procedure import all_margins

RATE = 400.0


def rbj_peaking(fs, f0, gain_db, q):
    """The audio-EQ cookbook's peaking filter (b, a), a0-normalised: an independent form."""
    a_ = 10 ** (gain_db / 40.0)
    w0 = 2 * np.pi * f0 / fs
    alpha = np.sin(w0) / (2 * q)
    b = np.array([1 + alpha * a_, -2 * np.cos(w0), 1 - alpha * a_])
    a = np.array([1 + alpha / a_, -2 * np.cos(w0), 1 - alpha / a_])
    return b / a[0], a / a[0]


def by_hand(centre, bandwidth):
    """ArduPilot's Q from the bandwidth as octaves about the centre, computed here."""
    octaves = 2 * np.log2(centre / (centre - bandwidth / 2))
    return np.sqrt(2 ** octaves) / (2 ** octaves - 1)


@pytest.mark.parametrize("centre, width, att", [(80.0, 40.0, 40.0), (50.0, 20.0, 20.0),
                                                (150.0, 60.0, 30.0)])
def test_the_notch_is_a_cookbook_peaking_cut_of_its_attenuation(centre, width, att):
    a, q = ap_notch_shape(centre, width, att)
    assert a == pytest.approx(10 ** (-att / 40)) and q == pytest.approx(by_hand(centre, width))
    b0, b1, b2, a1, a2 = ap_notch_coefficients(1 / RATE, centre, a, q)
    # ArduPilot's b0 = 1 + alpha A^2 over a0 = 1 + alpha is the cookbook's peaking filter of
    # gain -att dB with its alpha scaled by A (Q / A)
    b, aa = rbj_peaking(RATE, centre, -att, q / a)
    np.testing.assert_allclose([b0, b1, b2], b, atol=1e-12)
    np.testing.assert_allclose([1.0, a1, a2], aa, atol=1e-12)
    _, h = signal.freqz([b0, b1, b2], [1.0, a1, a2], worN=[centre, 0.0, RATE / 2], fs=RATE)
    assert 20 * np.log10(abs(h[0])) == pytest.approx(-att, abs=1e-9)  # its depth, at centre
    np.testing.assert_allclose(abs(h[1:]), 1.0, atol=1e-12)           # all through at 0, fs/2


def _noisy_rates(kruk, params, n=400):
    """The measured roll rate with ArduPilot's gyro path set by `params`, open loop, the
    body at rest, and the same samples with every filter off."""
    from rotortune.sim.run import simulate

    duty = np.zeros((n, kruk.n_motors))
    state0 = np.zeros(9)
    state0[0] = 1.0
    out = []
    for p in (params, {"INS_GYRO_FILTER": 0.0}):
        tr = simulate(kruk, "roll-step", Controller(structure="ardupilot", params=p),
                      plant="full", duty=duty, duration_s=n / RATE, state0=state0, seed=3,
                      options=SimOptions(motor_lag=False))
        out.append(tr.measured["roll_rate_rad_s"])
    return out


def _cascade(noisy, centres, width, att):
    """scipy's lfilter through one notch per centre (the test's own design), each started at
    the first sample as the kernel starts its filters."""
    a = 10 ** (-att / 40)
    q = by_hand(centres[0], width)
    y = noisy
    for f in centres:
        b, aa = rbj_peaking(RATE, f, -att, q / a)
        y, _ = signal.lfilter(b, aa, y, zi=signal.lfilter_zi(b, aa) * y[0])
    return y


def test_the_kernel_notches_the_rate_at_each_harmonic_as_scipy_filters_it():
    kruk = load_vehicle("kruk")
    params = {"INS_HNTCH_ENABLE": 1, "INS_HNTCH_FREQ": 60.0, "INS_HNTCH_BW": 30.0,
              "INS_HNTCH_ATT": 40.0, "INS_HNTCH_HMNCS": 7, "INS_HNTCH_MODE": 0,
              "INS_GYRO_FILTER": 0.0}
    got, noisy = _noisy_rates(kruk, params)
    assert np.std(noisy) > 0.01
    # harmonics 60, 120, 180 Hz: all below 0.48 of the 400 Hz rate (192 Hz)
    np.testing.assert_allclose(got, _cascade(noisy, [60.0, 120.0, 180.0], 30.0, 40.0),
                               atol=1e-12)
    assert np.abs(got - noisy).max() > 0.01
    # at 70 Hz the third harmonic (210 Hz) is at or above 192 Hz: ArduPilot leaves it off
    params.update(INS_HNTCH_FREQ=70.0)
    got, noisy = _noisy_rates(kruk, params)
    np.testing.assert_allclose(got, _cascade(noisy, [70.0, 140.0], 30.0, 40.0), atol=1e-12)


def test_in_throttle_mode_the_centre_scales_with_the_square_root_of_the_throttle():
    """Before the first mix the throttle is MOT_THST_HOVER: at twice the reference throttle
    the notch sits sqrt(2) above INS_HNTCH_FREQ (open loop, no mix ever moves it)."""
    kruk = load_vehicle("kruk")
    hover = 0.4
    params = {"INS_HNTCH_ENABLE": 1, "INS_HNTCH_FREQ": 50.0, "INS_HNTCH_BW": 25.0,
              "INS_HNTCH_ATT": 30.0, "INS_HNTCH_HMNCS": 1, "INS_HNTCH_MODE": 1,
              "INS_HNTCH_REF": hover / 2, "MOT_THST_HOVER": hover, "INS_GYRO_FILTER": 0.0}
    got, noisy = _noisy_rates(kruk, params)
    # the shape (Q) is fixed at the base frequency; the centre moves
    a = 10 ** (-30.0 / 40)
    b, aa = rbj_peaking(RATE, 50.0 * np.sqrt(2), -30.0, by_hand(50.0, 25.0) / a)
    want, _ = signal.lfilter(b, aa, noisy, zi=signal.lfilter_zi(b, aa) * noisy[0])
    np.testing.assert_allclose(got, want, atol=1e-12)
    # FM_RAT: below the reference throttle the centre stays at FREQ (default ratio 1)
    params.update(INS_HNTCH_REF=2 * hover)
    got, noisy = _noisy_rates(kruk, params)
    np.testing.assert_allclose(got, _cascade(noisy, [50.0], 25.0, 30.0), atol=1e-12)


def test_the_notch_costs_phase_margin_and_the_model_follows_the_kernel():
    """A low harmonic notch on Kruk's ArduPilot stock gains: the roll loop's phase margin
    drops, and the linear model (the notch at the corner's hover throttle) closed follows the
    kernel's response to a small rate step (less its run without one) to 1 %."""
    kruk = load_vehicle("kruk")
    notch = {"INS_HNTCH_ENABLE": 1, "INS_HNTCH_FREQ": 20.0, "INS_HNTCH_BW": 10.0,
             "INS_HNTCH_ATT": 40.0, "INS_HNTCH_HMNCS": 3, "INS_HNTCH_MODE": 1,
             "INS_HNTCH_REF": 0.2}
    bare_g = gains_vector(Controller(structure="ardupilot"), kruk)
    g = gains_vector(Controller(structure="ardupilot", params=notch), kruk)
    bare = all_margins(kruk, bare_g, ("roll",), options=SimOptions())["roll"]["inner"]
    notched = all_margins(kruk, g, ("roll",), options=SimOptions())["roll"]["inner"]
    assert notched["phase_margin_deg"] < bare["phase_margin_deg"] - 1.0
    gap, plant = rate_loop_model_gap(kruk, g)
    assert plant.throttle > 0.2  # above the reference: the notch sits above 20 Hz
    assert gap < 0.01
