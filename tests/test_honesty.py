"""The honesty trend (jamrheo.analysis.honesty): a random-effects fit of how far stated errors
undercount the seed scatter, checked against synthetic groups drawn from a known law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from jamrheo.analysis.honesty import REF_PARTICLE_STRAINS, HonestyGroup, HonestyTrend, fit_trend, tail_probability


def _draw(
    rng: np.random.Generator, m: int, r_ref: float, slope: float, spread: float, seeds: int = 8
) -> list[HonestyGroup]:
    """Groups whose true ratio follows the model, and whose observed q is r^2 chi2_k / k."""
    out = []
    for _ in range(m):
        n = float(rng.choice([500, 1000, 2000, 4000]))
        strain = float(rng.uniform(5, 40))
        r = r_ref * (n * strain / REF_PARTICLE_STRAINS) ** slope * math.exp(spread * rng.standard_normal())
        k = seeds - 1
        out.append(HonestyGroup(r * r * rng.chisquare(k) / k, seeds, n, strain))
    return out


def test_a_known_trend_is_recovered_within_its_error() -> None:
    rng = np.random.default_rng(7)
    groups = _draw(rng, 150, r_ref=1.5, slope=-0.3, spread=0.1)
    f = fit_trend(groups)
    assert abs(f.slope + 0.3) < 3 * f.slope_err and f.slope_err < 0.08
    assert f.r_ref == pytest.approx(1.5, rel=0.1)
    assert 0.0 <= f.spread < 0.2
    # a constant with spread describes the data worse by far more than chance (2 dNLL >> 1)
    assert 2 * (fit_trend(groups, trend=False).nll - f.nll) > 15


def test_without_spread_or_trend_in_the_data_none_is_claimed() -> None:
    rng = np.random.default_rng(11)
    groups = _draw(rng, 150, r_ref=1.2, slope=0.0, spread=0.0)
    f = fit_trend(groups)
    assert abs(f.slope) < 3 * f.slope_err
    # 8-seed sampling alone, not a spread between groups: the likelihood does not ask for one
    assert 2 * (fit_trend(groups, spread=False).nll - f.nll) < 4
    # and the 90th percentile of r stays near its median: the bound is the law, not the sampling noise
    assert f.upper(2000, 10) == pytest.approx(f.median(2000, 10), rel=0.17)


def test_upper_is_the_quantile_of_the_law() -> None:
    f = HonestyTrend(r_ref=1.4, slope=-0.3, slope_err=0.1, spread=0.2, nll=0.0, groups=10)
    x = 500 * 9 / REF_PARTICLE_STRAINS
    assert f.median(500, 9) == pytest.approx(1.4 * x**-0.3)
    assert f.upper(500, 9, 0.9) == pytest.approx(1.4 * x**-0.3 * math.exp(stats.norm.ppf(0.9) * 0.2))
    assert f.upper(2000, 40) < f.upper(2000, 10)  # longer runs are the more honest
    assert HonestyTrend.from_dict(f.to_dict()) == f


def test_tail_probabilities_of_groups_drawn_from_the_fit_are_uniform() -> None:
    rng = np.random.default_rng(3)
    truth = HonestyTrend(r_ref=1.3, slope=-0.2, slope_err=0.0, spread=0.15, nll=0.0, groups=0)
    groups = _draw(rng, 2000, truth.r_ref, truth.slope, truth.spread)
    t = np.array([tail_probability(truth, g) for g in groups])
    assert stats.kstest(t, "uniform").pvalue > 0.01
    # and a fit that understates the ratio puts too many groups in the upper tail
    low = HonestyTrend(r_ref=1.0, slope=-0.2, slope_err=0.0, spread=0.15, nll=0.0, groups=0)
    assert np.mean([tail_probability(low, g) < 0.1 for g in groups]) > 0.2


@pytest.mark.parametrize(
    "args",
    [(math.nan, 8, 2000, 10), (-1.0, 8, 2000, 10), (1.0, 1, 2000, 10), (1.0, 8, 0, 10), (1.0, 8, 2000, -1)],
)
def test_bad_groups_are_refused(args: tuple[float, int, float, float]) -> None:
    with pytest.raises(ValueError, match="HonestyGroup"):
        HonestyGroup(*args)


def test_too_few_groups_are_refused() -> None:
    with pytest.raises(ValueError, match="too few"):
        fit_trend([HonestyGroup(1.0, 8, 2000, 10), HonestyGroup(1.2, 8, 1000, 10)])
