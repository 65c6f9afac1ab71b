"""The certificate: the Clopper-Pearson bound against the binomial, the reduction against
the samples it reduces."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from rotortune.airframe.vehicle import load_vehicle
from rotortune.campaign.certificate import certificate, clopper_pearson_lower
from rotortune.campaign.check import Campaign, fly
from rotortune.control.layout import G_P
from rotortune.dynamics.compile import gains_vector


@pytest.mark.parametrize("k, n", [(1, 1), (7, 10), (95, 100), (998, 1000), (10000, 10000)])
def test_the_bound_is_where_seeing_as_many_successes_becomes_five_percent_likely(k, n):
    p = clopper_pearson_lower(k, n)
    assert stats.binom.sf(k - 1, n, p) == pytest.approx(0.05, rel=1e-6)  # P(X >= k | p)
    assert p < k / n


def test_no_success_bounds_nothing():
    assert clopper_pearson_lower(0, 50) == 0.0


def test_a_certificate_reduces_its_samples():
    kruk = load_vehicle("kruk")
    g = gains_vector(kruk.spec.controller)
    g[G_P] *= 12.0  # roll rate P far too high: most samples oscillate or diverge
    c = Campaign.of(kruk, g, "roll-step", seed=2, duration_s=3.0)
    r = fly(c, 12)
    cert = certificate(c, r, worst=3)
    ok = int(np.sum(r.status == 0))
    assert cert["samples"] == 12 and cert["stable"] == ok < 12
    assert cert["stable_fraction"] == ok / 12
    assert cert["stable_fraction_lower_95"] == clopper_pearson_lower(ok, 12)
    assert sum(cert["status_counts"].values()) == 12
    # the second bound, by hand from the samples: stable and every margin met
    from rotortune.campaign.certificate import meets_margins

    meets = int(np.sum((r.status == 0) & meets_margins(r)))
    assert cert["meets_requirements"] == meets <= ok
    assert cert["meets_requirements_lower_95"] == clopper_pearson_lower(meets, 12)
    worst = cert["worst"]
    assert [w["status"] for w in worst] == sorted(
        (w["status"] for w in worst),
        key=["diverged", "oscillating", "not tracking", "stable"].index)
    assert worst[0]["status"] != "stable" and worst[0]["reasons"]
    roll = cert["margins"]["roll"]["inner"]["gain_margin_db"]
    assert roll["worst"] == pytest.approx(np.nanmin(r.margins[:, 0, 0, 0]))
    assert roll["q50"] == pytest.approx(np.quantile(r.margins[:, 0, 0, 0], 0.5,
                                                    method="inverted_cdf"))
    finite = np.isfinite(r.ise[:, 0])
    if finite.all():
        assert cert["tracking"]["roll"]["ise"]["worst"] == pytest.approx(r.ise[:, 0].max())
    else:
        assert cert["tracking"]["roll"]["ise"]["worst"] is None  # a diverged run: infinite
