"""PX4's static gyro notches (IMU_GYRO_NF0/NF1): the discrete design against scipy's, the
kernel's gyro path against scipy's filtering of the same samples, and the margins with a
notch on against the kernel (its linear model to first order; the phase it costs)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from cases import rate_loop_model_gap
from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.dynamics.kernel import notch_coefficients
from rotortune.tuning.procedure import all_margins

RATE = 400.0


@pytest.mark.parametrize("centre, width", [(50.0, 20.0), (100.0, 30.0), (140.0, 10.0)])
def test_the_notch_is_scipys_iirnotch(centre, width):
    b0, b1, b2, a1, a2 = notch_coefficients(1 / RATE, centre, width)
    b, a = signal.iirnotch(centre, centre / width, fs=RATE)
    np.testing.assert_allclose([b0, b1, b2], b, atol=1e-12)
    np.testing.assert_allclose([1.0, a1, a2], a, atol=1e-12)
    w, h = signal.freqz([b0, b1, b2], [1.0, a1, a2], worN=[centre, centre + width / 2, 1.0],
                        fs=RATE)
    assert abs(h[0]) < 1e-9                                 # nothing through at the centre
    assert abs(h[1]) == pytest.approx(np.sqrt(0.5), rel=0.05)  # -3 dB half a width away
    assert abs(h[2]) == pytest.approx(1.0, abs=1e-3)         # and all of the low rates


def _px4(vehicle, **params):
    return gains_vector(Controller(structure="px4", params=params), vehicle)


def test_the_kernel_notches_the_measured_rate_as_scipy_filters_it():
    """Open loop, the body at rest, sensor noise on: the rate the controller sees is the
    noisy sample through the notch (the low-pass off here), as scipy's lfilter gives it, both
    started at the first sample."""
    from rotortune.sim.run import simulate

    kruk = load_vehicle("kruk")
    params = {"IMU_GYRO_NF0_FRQ": 60.0, "IMU_GYRO_NF0_BW": 25.0, "IMU_GYRO_CUTOFF": 0.0}
    ctl = Controller(structure="px4", params=params)
    n = 400
    duty = np.full((n, kruk.n_motors), 0.0)
    state0 = np.zeros(9)
    state0[0] = 1.0
    tr = simulate(kruk, "roll-step", ctl, plant="full", duty=duty, duration_s=n / RATE,
                  state0=state0, seed=3, options=SimOptions(motor_lag=False))
    got = tr.measured["roll_rate_rad_s"]  # what the controller uses: the filtered rate
    noisy = simulate(kruk, "roll-step", Controller(structure="px4", params={
        "IMU_GYRO_CUTOFF": 0.0}), plant="full", duty=duty, duration_s=n / RATE,
        state0=state0, seed=3, options=SimOptions(motor_lag=False)).measured["roll_rate_rad_s"]
    assert np.std(noisy) > 0.01  # the noise is there
    b, a = signal.iirnotch(60.0, 60.0 / 25.0, fs=RATE)
    zi = signal.lfilter_zi(b, a) * noisy[0]
    want, _ = signal.lfilter(b, a, noisy, zi=zi)
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.abs(got - noisy).max() > 0.01  # and the notch changed it


def test_a_notch_costs_phase_margin_and_the_model_still_is_the_kernel():
    """A notch at 25 Hz on Kruk's PX4 stock gains: the roll loop's margins drop (its phase
    lag near crossover), and the rate loop's linear model with the notch, closed, follows the
    kernel's response to a small rate step (less its run without one) to 1 %."""
    kruk = load_vehicle("kruk")
    g = _px4(kruk, IMU_GYRO_NF0_FRQ=25.0, IMU_GYRO_NF0_BW=20.0)
    bare = all_margins(kruk, _px4(kruk), ("roll",), options=SimOptions())["roll"]["inner"]
    notched = all_margins(kruk, g, ("roll",), options=SimOptions())["roll"]["inner"]
    assert notched["phase_margin_deg"] < bare["phase_margin_deg"] - 1.0
    assert notched["delay_margin_s"] < bare["delay_margin_s"]
    gap, plant = rate_loop_model_gap(kruk, g)
    assert gap < 0.01


# ------------------------------------------------------------- PX4's ESC-RPM notches
def test_the_esc_rpm_notches_sit_on_each_rotor_as_scipy_filters_them():
    """IMU_GYRO_DNF_EN 1: every motor's rotor (its speed curve at its duty: 76.65 Hz at 0.5
    on Kruk at 25.2 V) gets a notch per harmonic below Nyquist; off at the first sample (the
    rotors still), each switched on at its input. The reference: scipy's iirnotch per stage,
    filtered sample by sample here."""
    from rotortune.sim.run import compiled, simulate

    kruk = load_vehicle("kruk")
    n, duty_level, volts = 400, 0.5, 25.2
    c = compiled(kruk).rotor_speed
    w = c[:, 0] + c[:, 1] * duty_level + c[:, 2] * duty_level ** 2 + volts * (
        c[:, 3] + c[:, 4] * duty_level + c[:, 5] * duty_level ** 2)
    rotor_hz = w / (2 * np.pi)
    assert np.all(rotor_hz > 70)  # the bench's rpm fit: every rotor turns
    base = {"IMU_GYRO_CUTOFF": 0.0}
    dnf = {**base, "IMU_GYRO_DNF_EN": 1, "IMU_GYRO_DNF_HMC": 3, "IMU_GYRO_DNF_MIN": 25.0,
           "IMU_GYRO_DNF_BW": 15.0}
    duty = np.full((n, kruk.n_motors), duty_level)
    state0 = np.zeros(9)
    state0[0] = 1.0
    out = []
    for params in (dnf, base):
        # every low-pass off (the run's too): the notches switch on at the second sample,
        # so they do not commute with a filter that ran from the first
        tr = simulate(kruk, "roll-step", Controller(structure="px4", params=params),
                      plant="full", duty=duty, duration_s=n / RATE, state0=state0, seed=3,
                      options=SimOptions(motor_lag=False, gyro_cutoff_hz=0.0))
        assert tr.steps == n
        out.append(tr.measured["roll_rate_rad_s"])
    got, noisy = out
    # the third harmonic (230 Hz) is above the 200 Hz Nyquist: two notches per motor
    stages = [(f * h) for f in rotor_hz for h in (1, 2) if f * h < RATE / 2]
    assert len(stages) == 2 * kruk.n_motors
    want = noisy.copy()
    for f in stages:
        b, a = signal.iirnotch(f, f / 15.0, fs=RATE)
        y, z1, z2 = want.copy(), 0.0, 0.0
        for i in range(1, n):  # on from the second sample, started at its input
            if i == 1:
                z1 = z2 = want[1] / (a.sum())
            d0 = want[i] - a[1] * z1 - a[2] * z2
            y[i] = b[0] * d0 + b[1] * z1 + b[2] * z2
            z1, z2 = d0, z1
        want = y
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.abs(got - noisy).max() > 0.01


def test_esc_rpm_notches_cost_phase_and_the_model_still_is_the_kernel():
    """Low ESC-RPM notches (the rotors at ~100 Hz hover, their half-speed sub-harmonic-free
    fundamentals notched wide) on Kruk's PX4 stock gains: the roll loop's margins drop, and
    the loop model with a notch at each rotor's hover frequency, closed, follows the kernel's
    response to a small rate step (less its run without one) to 1 %."""
    kruk = load_vehicle("kruk")
    g = _px4(kruk, IMU_GYRO_DNF_EN=1, IMU_GYRO_DNF_HMC=1, IMU_GYRO_DNF_MIN=25.0,
             IMU_GYRO_DNF_BW=30.0)
    bare = all_margins(kruk, _px4(kruk), ("roll",), options=SimOptions())["roll"]["inner"]
    notched = all_margins(kruk, g, ("roll",), options=SimOptions())["roll"]["inner"]
    assert notched["phase_margin_deg"] < bare["phase_margin_deg"] - 0.2
    gap, plant = rate_loop_model_gap(kruk, g)
    assert len(plant.rotor_hz) == kruk.n_motors and min(plant.rotor_hz) > 90
    assert gap < 0.01


@pytest.mark.parametrize("cutoff", [20.0, 40.0, 80.0, 150.0])
def test_the_low_pass_is_scipys_butterworth(cutoff):
    """LowPassFilter2p (PX4's IMU_GYRO_CUTOFF and D-term filter, ArduPilot's
    INS_GYRO_FILTER) is the bilinear second-order Butterworth, prewarped at its cutoff:
    scipy's butter(2, ...), -3 dB at the cutoff."""
    from rotortune.dynamics.kernel import butterworth2_coefficients

    b0, b1, b2, a1, a2 = butterworth2_coefficients(1 / RATE, cutoff)
    b, a = signal.butter(2, cutoff, fs=RATE)
    np.testing.assert_allclose([b0, b1, b2], b, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose([1.0, a1, a2], a, rtol=1e-12, atol=1e-15)
    _, h = signal.freqz([b0, b1, b2], [1.0, a1, a2], worN=[0.0, cutoff], fs=RATE)
    assert abs(h[0]) == pytest.approx(1.0) and abs(h[1]) == pytest.approx(np.sqrt(0.5))
