"""The Monte Carlo's statistics against scipy and against their definitions."""
import math

import numpy as np
import pytest
from scipy import stats

from falco_fsw.app.mcreport import ellipse95, quantile_ci, spearman, trace_bands


@pytest.mark.parametrize("n, q", [(20, 0.5), (200, 0.95), (1000, 0.95), (1000, 0.99), (1000, 0.5), (37, 0.9)])
def test_quantile_interval_is_the_binomial_order_statistic_interval(n, q):
    x = np.random.default_rng(n).normal(size=n)
    r = quantile_ci(x, q)
    xs = np.sort(x)
    assert r["estimate"] == xs[math.ceil(n * q) - 1] == np.quantile(x, q, method="inverted_cdf")
    B = stats.binom(n, q)
    lo, hi = r["low_rank"], r["high_rank"]
    # the exact coverage P(l <= B <= u - 1), and each tail within α/2
    p_lo = B.cdf(lo - 1) if lo >= 1 else 0.0
    p_hi = B.cdf(hi - 1) if hi <= n else 1.0
    assert r["coverage"] == pytest.approx(p_hi - p_lo, abs=1e-9)
    assert p_lo <= 0.025 + 1e-12 and 1 - p_hi <= 0.025 + 1e-12
    # and the ranks are the tightest such: one rank in would break a tail
    if lo >= 1:
        assert B.cdf(lo) > 0.025
    if hi <= n:
        assert B.cdf(hi - 2) < 0.975
    if lo >= 1:
        assert r["low"] == xs[lo - 1]
    if hi <= n:
        assert r["high"] == xs[hi - 1]


def test_a_tail_beyond_the_sample_has_no_bound_rather_than_an_invented_one():
    r = quantile_ci(np.arange(50.0), 0.99)
    assert r["high"] is None and r["estimate"] == 49.0
    # and its stated coverage holds: over many samples of a known distribution, ξ_q is inside
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(400):
        r = quantile_ci(rng.exponential(size=200), 0.95)
        xi = -math.log(0.05)
        hits += (r["low"] is None or r["low"] <= xi) and (r["high"] is None or xi <= r["high"])
    assert hits / 400 >= 0.93


def test_spearman_matches_scipy_with_ties():
    rng = np.random.default_rng(3)
    x = rng.integers(0, 6, 300).astype(float)          # many ties
    y = x + rng.normal(size=300)
    assert spearman(x, y) == pytest.approx(stats.spearmanr(x, y).statistic, abs=1e-12)
    assert spearman(np.ones(10), np.arange(10)) is None


def test_landing_ellipse_of_a_known_gaussian():
    rng = np.random.default_rng(5)
    cov = np.array([[400.0, 120.0], [120.0, 100.0]])
    p = rng.multivariate_normal([30.0, -5.0], cov, size=20000)
    e = ellipse95(p[:, 0], p[:, 1])
    lam = np.linalg.eigvalsh(cov)
    assert e["mean_y_m"] == pytest.approx(30.0, abs=0.5) and e["mean_z_m"] == pytest.approx(-5.0, abs=0.5)
    assert e["semi_major_m"] == pytest.approx(math.sqrt(lam[1] * 5.991), rel=0.03)
    assert e["semi_minor_m"] == pytest.approx(math.sqrt(lam[0] * 5.991), rel=0.03)
    # 95 % of the points inside it
    d = p - [e["mean_y_m"], e["mean_z_m"]]
    m2 = np.einsum("ij,jk,ik->i", d, np.linalg.inv(np.asarray(e["cov_m2"])), d)
    assert np.mean(m2 <= 5.991) == pytest.approx(0.95, abs=0.01)


def test_bands_are_per_instant_quantiles():
    dev = np.arange(100.0)[:, None] * np.ones((1, 3))
    b = trace_bands(np.array([0.0, 0.1, 0.2]), dev)
    assert b["p50"] == [49.0, 49.0, 49.0] and b["p05"] == [4.0] * 3 and b["p95"] == [94.0] * 3
