"""Margins against the hand-computed margins of a discrete P loop on an integrator."""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.control.layout import G_OUTER, G_P, N_GAINS
from rotortune.tuning.margins import loop_margins

DT = 1 / 400.0


def gains(kp, kth=0.0):
    g = np.zeros(N_GAINS)  # the cascade: no firmware block
    g[G_P], g[G_OUTER] = kp, kth
    return g


@pytest.mark.parametrize("kp, inertia", [(0.2, 0.03), (4.0, 0.31), (1.0, 0.05)])
def test_p_rate_loop_on_an_integrator(kp, inertia):
    # L(z) = k / (z - 1), k = kp T / I: |L| = 1 where 2 sin(wT/2) = k,
    # phase -(pi/2 + wT/2): PM = 90 deg - wT/2; phase -pi at w = pi / T where |L| = k / 2.
    k = kp * DT / inertia
    wc = 2 / DT * np.arcsin(k / 2)
    inner, _ = loop_margins(inertia, gains(kp), "roll", dt=DT)
    assert inner.phase_margin_deg == pytest.approx(90 - np.rad2deg(wc * DT / 2), abs=1e-3)
    assert inner.gain_margin_db == pytest.approx(20 * np.log10(2 / k), abs=1e-3)
    assert inner.crossover_hz == pytest.approx(wc / (2 * np.pi), rel=1e-4)
    assert inner.delay_margin_s == pytest.approx(np.deg2rad(inner.phase_margin_deg) / wc, rel=1e-4)


def test_lag_and_filters_cost_phase_and_outer_loop_is_slower():
    g = gains(4.0, 5.0)
    g[2], g[3], g[5] = 2.0, 0.08, 30.0  # i, d, d cutoff
    plain, outer = loop_margins(0.31, g, "roll", dt=DT)
    lagged, _ = loop_margins(0.31, g, "roll", dt=DT, lag_s=0.06, gyro_cutoff_hz=80.0,
                             compute_delay=True)
    assert lagged.phase_margin_deg < plain.phase_margin_deg
    assert outer.crossover_hz < plain.crossover_hz
    assert plain.ok
