"""Steady-state statistics of correlated time series (stress, coordination, ...).

A sheared DEM run produces time series such as the pressure ``p(t)`` and the
shear stress ``tau(t)``.  Successive samples are strongly correlated (near
jamming ``p(t)`` fluctuates over orders of magnitude, paper Sec. IV), so the
naive ``std / sqrt(n)`` badly underestimates the error of a time average.
This module provides, as plain functions on 1-D numpy arrays:

* :func:`block_standard_error` -- Flyvbjerg-Petersen blocking with the
  automatic level choice of Jonsson (2018);
* :func:`integrated_autocorr_time` / :func:`autocorr_standard_error` --
  Sokal's automatic windowing of the autocorrelation function;
* :func:`detect_transient` -- MSER-5 truncation of the start-up transient;
* :func:`ratio_estimate` -- ``<a>/<b>`` (the stress ratio ``eta = tau/p``)
  with a delta-method error that includes the a-b cross-correlation;
* :func:`drift_test` -- a linear trend over the steady part, judged against
  its autocorrelation-aware error (a flow that keeps heating has no steady
  state, whatever its blocking error says);
* :func:`assess` -- all of the above for a dict of series, with a
  converged / not converged verdict against a relative-error target.

Conventions
-----------
``tau_int`` follows Sokal: ``tau_int = 1/2 + sum_{t>=1} rho(t)``, so that
``var(mean) = 2 tau_int var(x) / n`` and ``tau_int = 1/2`` for iid data; the
number of effective independent samples is ``n_eff = n / (2 tau_int)``.
An error that cannot be estimated (fewer than two samples) is reported as
``inf`` so that any comparison against a target fails safely; only empty or
non-finite input raises ``ValueError``.

References
----------
H. Flyvbjerg and H. G. Petersen, J. Chem. Phys. 91, 461 (1989).
M. Jonsson, Phys. Rev. E 98, 043304 (2018).
A. D. Sokal, "Monte Carlo methods in statistical mechanics" (Cargese 1996).
K. P. White, Simulation 69, 323 (1997); White, Cobb & Spratt (2000) (MSER-5).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from scipy import stats as _sps

__all__ = [
    "BlockingEstimate",
    "BlockingAnalysis",
    "RatioEstimate",
    "ObservableStats",
    "SteadyState",
    "blocking_analysis",
    "block_standard_error",
    "integrated_autocorr_time",
    "autocorr_standard_error",
    "detect_transient",
    "ratio_estimate",
    "Drift",
    "drift_test",
    "DRIFT_Z",
    "relative_error",
    "assess",
]

#: Significance of Jonsson's chi-square test for residual block correlation.
BLOCKING_ALPHA = 0.01
#: A blocking estimate built from fewer blocks than this is flagged unreliable
#: (the relative error of the error itself is ~ 1/sqrt(2 n_blocks) ~ 18 %).
MIN_BLOCKS = 16
#: Sokal's window constant: the window M is the smallest with M >= c tau(M).
SOKAL_C = 5.0
#: MSER batch size (MSER-5) and the largest truncation, as a fraction of n.
MSER_BATCH = 5
MSER_MAX_FRACTION = 0.5
#: A drift is significant when its slope exceeds this many standard errors
#: (two-sided; ~6e-7 for a Gaussian slope estimate).  Near phi_c the stress
#: has correlations over ten strains and more, which no error from one run's
#: series sees, and the z-scores of stationary runs spread 1.5-1.9x wider
#: than a unit normal (N = 500, phi = 0.58, gamma_hat = 3e-3): 5 keeps their
#: false-alarm rate below ~1 % while the heating flows of docs/stability.md
#: reach z = 5-100.
DRIFT_Z = 5.0
#: Fewest samples a drift is judged on (fewer: no verdict, never a drift).
DRIFT_MIN_SAMPLES = 40
#: Few-sample widening of the slope error, ``sqrt(1 + DRIFT_NEFF_C / n_eff)``:
#: with n_eff effective samples in the residuals their error is itself uncertain
#: and biased low, and z = slope / error spreads wider than a unit normal (by
#: 1.4x at n_eff = 10, 2.8x at 2, for AR(1) series; calibrated on those).
DRIFT_NEFF_C = 12.0
#: Fewest effective samples in the residuals for a drift verdict: below it even
#: the widened error misses (|z| > 4 in ~7 % of AR(1) series at n_eff = 2).
DRIFT_MIN_NEFF = 8.0


# --------------------------------------------------------------------------
# input handling


def _as_series(x, name: str = "x") -> np.ndarray:
    """Return ``x`` as a finite 1-D float array; raise ValueError otherwise."""
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D series, got shape {a.shape}")
    if a.size == 0:
        raise ValueError(f"{name}: empty series")
    if not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise ValueError(f"{name}: series contains {bad} NaN/inf value(s)")
    return a


def _is_constant(a: np.ndarray) -> bool:
    # Also a series whose variance underflows to 0 (a spread below ~1e-154, e.g.
    # [0, 1e-182]): no fluctuation is measurable in double precision, and the
    # estimators below would divide by that zero.
    return bool((a[0] == a[-1] and np.ptp(a) == 0.0) or a.var() == 0.0)


def relative_error(mean: float, se: float) -> float:
    """``se / |mean|``; ``inf`` when the mean is exactly 0 (unless se is 0 too).

    A near-zero mean gives a huge relative error on purpose: such an
    observable cannot meet a relative target and should be judged by its
    absolute error instead.
    """
    if se == 0.0:
        return 0.0
    if mean == 0.0:
        return float("inf")
    return float(se / abs(mean))


# --------------------------------------------------------------------------
# blocking


class BlockingEstimate(NamedTuple):
    """Result of :func:`block_standard_error` (unpacks as a 3-tuple)."""

    mean: float
    se: float
    #: Implied integrated autocorrelation time ``n se^2 / (2 var)``.
    tau_int: float


@dataclass(frozen=True)
class BlockingAnalysis:
    """Full Flyvbjerg-Petersen blocking table and the level chosen from it.

    Level ``k`` averages ``2**k`` consecutive samples (a trailing odd sample
    is dropped at each halving).  ``se_levels[k]`` is the naive standard
    error of the mean computed from the ``n_blocks[k]`` block means.
    """

    mean: float
    se: float
    tau_int: float
    level: int
    block_size: int
    n_blocks_chosen: int
    #: True if Jonsson's test passed at a level with >= MIN_BLOCKS blocks.
    reliable: bool
    n_blocks: np.ndarray = field(repr=False)
    se_levels: np.ndarray = field(repr=False)
    se_err_levels: np.ndarray = field(repr=False)
    test_stat: np.ndarray = field(repr=False)


def blocking_analysis(x, alpha: float = BLOCKING_ALPHA) -> BlockingAnalysis:
    """Blocking analysis of the mean of a correlated series.

    Rule for the plateau (Jonsson 2018, "automated blocking"): at each level
    ``k`` compute the variance ``s_k^2`` and the lag-1 autocovariance
    ``g_k`` of the block means, and the statistic

        M_j = sum_{k >= j} n_k [ (n_k - 1) s_k^2 / n_k^2 + g_k ]^2 / s_k^4,

    which is chi-square with (number of terms) degrees of freedom if the
    block means from level ``j`` on are uncorrelated (the first term inside
    the bracket removes the -s^2/n bias of g_k).  The chosen level is the
    smallest ``j`` with ``M_j`` below the ``1 - alpha`` quantile.  Compared
    to picking a "visual plateau", this is deterministic and uses all levels
    at once.  If no level passes, the last one is used and ``reliable`` is
    False.

    The first level at which correlation is *undetectable* still carries a
    residual bias: with blocks of size B the naive error squared is low by
    ~ (2/B) sum_t t rho(t) relative to its plateau (~8 % in se for AR(1)
    series, enough to spoil 95 % coverage).  Since the bias goes as 1/B, the
    returned error is the Richardson extrapolation
    ``sqrt(2 se_{j+1}^2 - se_j^2)`` (floored at ``se_j``) whenever level
    ``j + 1`` has at least ``MIN_BLOCKS // 2`` blocks, else ``se_j``.
    """
    a = _as_series(x)
    n = a.size
    mean = float(a.mean())
    if n < 2:
        inf = float("inf")
        return BlockingAnalysis(
            mean, inf, inf, 0, 1, n, False, np.array([n]), np.array([inf]), np.array([inf]), np.array([0.0])
        )
    if _is_constant(a):
        return BlockingAnalysis(
            mean, 0.0, 0.5, 0, 1, n, n >= MIN_BLOCKS, np.array([n]), np.array([0.0]), np.array([0.0]), np.array([0.0])
        )

    var0 = float(a.var())
    nk, s2, g = [], [], []
    y = a
    while y.size >= 2:
        d = y - y.mean()
        m = y.size
        nk.append(m)
        s2.append(float(d @ d) / m)
        g.append(float(d[:-1] @ d[1:]) / m)
        y = y[: m - (m % 2)]
        y = 0.5 * (y[0::2] + y[1::2])
    nk_a = np.asarray(nk, dtype=float)
    s2_a = np.asarray(s2)
    g_a = np.asarray(g)

    with np.errstate(divide="ignore", invalid="ignore"):
        terms = nk_a * ((nk_a - 1.0) * s2_a / nk_a**2 + g_a) ** 2 / s2_a**2
    # A level whose block means are all equal carries no correlation signal.
    terms = np.where(s2_a > 0.0, terms, 0.0)
    mstat = np.cumsum(terms[::-1])[::-1]
    dof = np.arange(len(nk), 0, -1)
    crit = _sps.chi2.ppf(1.0 - alpha, dof)
    passed = np.nonzero(mstat < crit)[0]
    level = int(passed[0]) if passed.size else len(nk) - 1

    se_levels = np.sqrt(s2_a / (nk_a - 1.0))
    se_err = se_levels / np.sqrt(2.0 * (nk_a - 1.0))
    se = float(se_levels[level])
    if level + 1 < len(nk) and nk[level + 1] >= MIN_BLOCKS // 2:
        # Richardson step: the blocked variance is low by ~ (2/B) sum_t t rho(t),
        # so 2 se(2B)^2 - se(B)^2 cancels the 1/B bias.  Floored at se(B):
        # for positive correlations the bias is only ever downwards.
        se = float(np.sqrt(max(2.0 * se_levels[level + 1] ** 2 - se**2, se**2)))
    tau = n * se**2 / (2.0 * var0)
    reliable = bool(passed.size) and nk[level] >= MIN_BLOCKS
    return BlockingAnalysis(
        mean, se, float(tau), level, 2**level, int(nk[level]), reliable, nk_a.astype(int), se_levels, se_err, mstat
    )


def block_standard_error(x, alpha: float = BLOCKING_ALPHA) -> BlockingEstimate:
    """``(mean, se, tau_int)`` of a correlated series by automated blocking.

    See :func:`blocking_analysis` for the plateau rule and the reliability
    flag.  ``se`` is ``inf`` for a single sample and ``0`` for a constant
    series; ``tau_int = n se^2 / (2 var)`` is the correlation time implied by
    the blocking error (0.5 for uncorrelated data).
    """
    r = blocking_analysis(x, alpha)
    return BlockingEstimate(r.mean, r.se, r.tau_int)


# --------------------------------------------------------------------------
# autocorrelation time


def _autocorr(a: np.ndarray) -> np.ndarray:
    """Normalised autocorrelation rho(t), t = 0..n-1 (biased 1/n estimator, FFT)."""
    n = a.size
    d = a - a.mean()
    nfft = 1 << int(2 * n - 1).bit_length()
    f = np.fft.rfft(d, nfft)
    acov = np.fft.irfft(f * np.conj(f), nfft)[:n]
    return acov / acov[0]


def _sokal(a: np.ndarray, c: float) -> tuple[float, int, bool]:
    """(tau_int, window, window_found) by Sokal's self-consistent window."""
    n = a.size
    if n < 2 or _is_constant(a):
        return 0.5, 0, n >= 2
    rho = _autocorr(a)
    taus = np.cumsum(rho) - 0.5  # tau(M) = 1/2 + sum_{t=1..M} rho(t)
    ok = np.arange(n) >= c * taus
    found = bool(ok.any())
    m = int(np.argmax(ok)) if found else n - 1
    # Clamp: a strongly alternating series can give a slightly negative sum.
    return float(max(taus[m], 0.0)), m, found


def integrated_autocorr_time(x, c: float = SOKAL_C) -> float:
    """Integrated autocorrelation time by Sokal's automatic windowing.

    ``tau(M) = 1/2 + sum_{t=1}^{M} rho(t)`` with the window ``M`` the
    smallest lag satisfying ``M >= c tau(M)`` (``c = 5``: the neglected tail
    is ~exp(-c) for an exponential decay while the variance of the estimate,
    ~ 2(2M+1)/n tau^2, stays small).  Returns 0.5 for a constant series or a
    single sample.  If no window satisfies the condition (series shorter than
    a few tau), the full-length sum is returned and cannot be trusted.
    """
    return _sokal(_as_series(x), c)[0]


def autocorr_standard_error(x, c: float = SOKAL_C) -> float:
    """Standard error of the mean, ``sqrt(2 tau_int var / n)`` (Sokal window).

    ``var`` is the 1/n sample variance; ``inf`` for a single sample.
    """
    a = _as_series(x)
    if a.size < 2:
        return float("inf")
    tau = _sokal(a, c)[0]
    return float(np.sqrt(2.0 * tau * a.var() / a.size))


# --------------------------------------------------------------------------
# start-up transient


def _mser(a: np.ndarray, batch: int, max_fraction: float) -> tuple[int, bool]:
    """(cut index, cut hit the search limit)."""
    k = a.size // batch
    if k < 4:
        return 0, False
    y = a[: k * batch].reshape(k, batch).mean(axis=1)
    y = y - y.mean()  # centring keeps the suffix sums accurate
    s1 = np.cumsum(y[::-1])[::-1]
    s2 = np.cumsum((y * y)[::-1])[::-1]
    dmax = max(int(max_fraction * k), 1)
    m = k - np.arange(dmax + 1)
    mser = (s2[: dmax + 1] / m - (s1[: dmax + 1] / m) ** 2) / m
    d = int(np.argmin(mser))
    return d * batch, d == dmax and dmax > 0


def detect_transient(x, batch: int = MSER_BATCH, max_fraction: float = MSER_MAX_FRACTION) -> int:
    """Index where the initial transient ends, by MSER-5.

    The series is cut into batches of ``batch`` samples (the leftover tail
    is ignored); for each truncation ``d`` (in batches) up to
    ``max_fraction`` of the series the marginal standard error

        MSER(d) = sum_{i > d} (Y_i - mean(Y_{d:}))^2 / (k - d)^2

    is computed and the minimiser is returned, converted to a sample index.
    Removing transient data lowers MSER (less spread); removing steady data
    raises it (fewer samples), so the minimum balances bias against variance.
    The search stops at half the series because near the end MSER is
    dominated by noise.  A minimum at that limit means the run is probably
    still relaxing (:func:`assess` flags it).  Series shorter than four
    batches give 0.
    """
    if batch < 1:
        raise ValueError("batch must be >= 1")
    return _mser(_as_series(x), batch, max_fraction)[0]


# --------------------------------------------------------------------------
# ratio of means


@dataclass(frozen=True)
class RatioEstimate:
    """``<a>/<b>`` with its standard error (e.g. ``eta = <tau>/<p>``)."""

    mean: float
    se: float
    rel_err: float
    tau_int: float


def ratio_estimate(a, b, alpha: float = BLOCKING_ALPHA) -> RatioEstimate:
    """Ratio of time averages ``R = <a>/<b>`` and its error (delta method).

    To first order ``R_hat - R = (a_bar - R b_bar) / b_bar``, i.e. the mean
    of the linearised series ``z_t = (a_t - R b_t) / <b>``.  Its blocking
    error therefore equals the delta-method error

        var(R) = [var(a_bar) - 2 R cov(a_bar, b_bar) + R^2 var(b_bar)] / b_bar^2

    with the variances *and covariance* of the means taken from the same
    blocking analysis -- the positive correlation of tau and p cancels most of
    their individual fluctuations, which is why eta is much better determined
    than either.  Note that this is the ratio of means (what the paper's
    eta = tau/p of time-averaged stresses is), not the mean of tau_t/p_t.
    """
    xa = _as_series(a, "a")
    xb = _as_series(b, "b")
    if xa.size != xb.size:
        raise ValueError(f"ratio: series lengths differ ({xa.size} vs {xb.size})")
    ma, mb = float(xa.mean()), float(xb.mean())
    if mb == 0.0:
        raise ValueError("ratio: the denominator has zero mean")
    r = ma / mb
    z = (xa - r * xb) / mb
    if xa.size < 2:
        return RatioEstimate(r, float("inf"), float("inf"), float("inf"))
    # z has zero mean by construction; only its spread matters.
    est = blocking_analysis(z, alpha)
    return RatioEstimate(r, est.se, relative_error(r, est.se), est.tau_int)


# --------------------------------------------------------------------------
# drift


@dataclass(frozen=True)
class Drift:
    """Linear trend of a series over a window (see :func:`drift_test`)."""

    #: Least-squares slope, per sample.
    slope: float
    #: Its standard error, from the autocorrelated residuals.
    slope_err: float
    #: ``slope / slope_err``.
    z: float
    #: Fitted change across the window over ``|mean|`` (e.g. 0.5: grew by half).
    change: float
    #: ``|z| > z_crit`` and ``|change| > rel_tol``.
    significant: bool

    @property
    def rising(self) -> bool:
        return self.significant and self.slope > 0


def drift_test(x, rel_tol: float = 0.0, z_crit: float = DRIFT_Z) -> Drift:
    """Does ``x`` trend up or down over its length, beyond its own fluctuations?

    Fits ``x_t = a + b t`` by least squares.  The samples are correlated, so
    the error of ``b`` is not the textbook one: for weights that vary slowly
    compared with the correlation time, ``var(b) = n se_r^2 / S_tt`` with
    ``S_tt = sum (t - t_mean)^2`` and ``se_r`` the standard error of the mean
    of the *residuals* ``x_t - a - b t`` (the larger of the blocking and the
    Sokal-window estimates), widened by ``sqrt(1 + DRIFT_NEFF_C / n_eff)``
    for the few-sample uncertainty of that error itself (``n_eff =
    var(r) / se_r^2``).  Detrending first matters: blocking the raw
    series would read the trend itself as correlation and inflate the error
    (a pure ramp would never be significant).  Intermittent series (stress
    near jamming) keep their large, correlated excursions in the residuals,
    so a burst widens the error instead of faking a trend.

    The drift is ``significant`` when ``|b| / se(b) > z_crit`` and the fitted
    change across the window exceeds ``rel_tol`` of ``|mean|`` (a trend too
    small to matter at the precision asked for is not reported).  Series
    shorter than :data:`DRIFT_MIN_SAMPLES`, residuals with fewer than
    :data:`DRIFT_MIN_NEFF` effective samples (a window of a few correlation
    times, where a slow fluctuation and a trend look alike) and constant
    series give a non-significant result (``slope_err = inf``).
    """
    a = _as_series(x)
    n = a.size
    nan = float("nan")
    if n < DRIFT_MIN_SAMPLES or _is_constant(a):
        return Drift(0.0, float("inf"), 0.0, 0.0, False)
    t = np.arange(n, dtype=float) - 0.5 * (n - 1)
    stt = float(t @ t)
    mean = float(a.mean())
    b = float(t @ (a - mean)) / stt
    resid = a - mean - b * t
    if _is_constant(resid):  # an exact ramp: no noise to compare with
        se_b = 0.0
    else:
        se_r = max(blocking_analysis(resid).se, autocorr_standard_error(resid))
        n_eff = float(resid.var()) / se_r**2
        if n_eff < DRIFT_MIN_NEFF:  # the window is a few correlation times: no verdict
            return Drift(b, float("inf"), 0.0, b * (n - 1) / abs(mean) if mean != 0.0 else nan, False)
        se_b = float(np.sqrt(n / stt) * se_r * np.sqrt(1.0 + DRIFT_NEFF_C / n_eff))
    z = b / se_b if se_b > 0 else (float("inf") if b > 0 else float("-inf") if b < 0 else 0.0)
    change = b * (n - 1) / abs(mean) if mean != 0.0 else nan
    significant = bool(abs(z) > z_crit and (mean == 0.0 or abs(change) > rel_tol))
    return Drift(b, se_b, float(z), float(change), significant)


# --------------------------------------------------------------------------
# steady-state assessment


@dataclass(frozen=True)
class ObservableStats:
    """Steady-state statistics of one observable, as used by :func:`assess`."""

    name: str
    n_total: int
    #: MSER-5 end of this observable's own transient.
    transient: int
    #: First sample used (the common cut, max over the requested keys).
    start: int
    n: int
    mean: float
    #: Blocking standard error (primary estimate).
    se: float
    #: Sokal-window standard error (cross-check).
    se_autocorr: float
    #: ``se / |mean|``; see :func:`relative_error`.
    rel_err: float
    #: Sokal integrated autocorrelation time (in samples).
    tau_int: float
    #: ``n / (2 tau_int)``.
    n_eff: float
    #: True if this observable's error is trustworthy and below the target.
    converged: bool
    notes: tuple[str, ...] = ()
    #: Trend over the steady part (:func:`drift_test`), for the ``drift_keys`` of :func:`assess`.
    drift: Drift | None = None


@dataclass(frozen=True)
class SteadyState:
    """Outcome of :func:`assess` for a dict of time series."""

    observables: dict[str, ObservableStats]
    #: Common first sample used for every observable.
    start: int
    #: Ratio estimate (``eta = <tau>/<p>`` by default) or None.
    eta: RatioEstimate | None
    #: Keys whose convergence was required.
    keys: tuple[str, ...]
    rel_err_target: float
    #: True if every requested key met the target with a trustworthy error.
    converged: bool
    #: Human-readable reasons why ``converged`` is False (empty otherwise).
    reasons: tuple[str, ...] = ()
    #: The ``drift_keys`` whose steady part trends significantly (no steady state).
    drifting: tuple[str, ...] = ()

    @property
    def steady(self) -> bool:
        """No observable tested for drift trends: the window looks stationary."""
        return not self.drifting

    def __getitem__(self, key: str) -> ObservableStats:
        return self.observables[key]


def _stats_for(
    name: str,
    full: np.ndarray,
    transient: int,
    start: int,
    rel_err_target: float,
    min_samples: int,
    min_eff: float,
    c: float,
    transient_at_limit: bool,
) -> ObservableStats:
    x = full[start:]
    n = x.size
    notes: list[str] = []
    blk = blocking_analysis(x)
    se_ac = autocorr_standard_error(x, c)
    tau, _, window_found = _sokal(x, c)
    n_eff = n / (2.0 * tau) if tau > 0 else float("inf")
    # Converge on the more pessimistic of the two error estimates.
    rel = relative_error(blk.mean, blk.se)
    rel_worst = max(rel, relative_error(blk.mean, se_ac))
    if n < min_samples:
        notes.append(f"only {n} samples after the transient (< {min_samples})")
    if not _is_constant(x):
        if not blk.reliable:
            # Near phi_c the stress stays correlated over more strain than a run holds: eight
            # seeds scatter 1.3-1.7x the stated errors there (docs/stability.md), and no blocking
            # of one run recovers it (the largest blocked error over >= 8 blocks gives 1.57x).
            notes.append("blocking found no uncorrelated level with enough blocks (the stated error is a lower bound)")
        if not window_found:
            notes.append("Sokal window not reached: series shorter than a few tau_int")
        if n_eff < min_eff:
            notes.append(f"only {n_eff:.1f} effective samples (< {min_eff:g})")
    if transient_at_limit:
        notes.append("transient cut hit the search limit: still relaxing?")
    if not rel_worst <= rel_err_target:
        notes.append(f"relative error {rel_worst:.3g} above target {rel_err_target:g}")
    return ObservableStats(
        name,
        int(full.size),
        int(transient),
        int(start),
        int(n),
        blk.mean,
        blk.se,
        se_ac,
        rel,
        tau,
        float(n_eff),
        not notes,
        tuple(notes),
    )


def assess(
    series: Mapping[str, np.ndarray],
    rel_err_target: float = 0.02,
    min_samples: int = 100,
    keys: Sequence[str] = ("p", "tau"),
    ratio: tuple[str, str] | None = ("tau", "p"),
    min_eff: float = 20.0,
    c: float = SOKAL_C,
    drift_keys: Sequence[str] = (),
    min_start: int = 0,
) -> SteadyState:
    """Steady-state means and errors of several observables, with a verdict.

    Parameters
    ----------
    series
        Name -> 1-D array of equally spaced samples, all of the same length
        (e.g. ``{"p": p_t, "tau": tau_t, "Z": z_t}``).
    rel_err_target
        Required ``se / |mean|`` for every key in ``keys``.
    min_samples
        Minimum number of samples after the transient cut.
    keys
        Observables that must converge.  ``"eta"`` may be listed when it is
        not itself a series: its ratio estimate must then converge too.
    ratio
        ``(numerator, denominator)`` for the ratio estimate reported as
        ``eta``; skipped (``None``) if either series is absent.
    min_eff
        Minimum number of effective independent samples ``n / (2 tau_int)``
        for an error bar to be trusted.
    drift_keys
        Series tested for a trend over the steady part (:func:`drift_test`,
        with ``rel_tol = rel_err_target``).  A significant trend means there
        is no steady state in the window: the series is listed in
        ``drifting``, the verdict is not converged and the first reasons say
        so (``"no steady state: p grows ..."``), whatever the error bars are.
    min_start
        Earliest sample the steady part may start at, whatever MSER finds (a
        start-up tail too small for MSER to see in one run; at most half the
        series is cut for it, and none of a series MSER would not cut either:
        fewer than four batches).

    Procedure: MSER-5 transient per requested key (and per ratio series),
    common cut = the largest of these (so all observables and the ratio use
    the same window; other series' own cuts are reported only), then
    blocking error (primary, reported as ``se``), Sokal ``tau_int`` and its
    error (cross-check).  An observable converges if ``n >= min_samples``,
    ``n_eff >= min_eff``, blocking is reliable, the Sokal window was found,
    the transient cut did not hit its search limit, and the larger of the two
    relative errors is <= target.  Short series never raise: they come back
    not converged with reasons.  Raises ValueError for empty input, NaN/inf,
    mismatched lengths or a requested key that is missing.
    """
    if not series:
        raise ValueError("assess: no series given")
    if not rel_err_target > 0:
        raise ValueError("assess: rel_err_target must be positive")
    data = {str(k): _as_series(v, str(k)) for k, v in series.items()}
    lengths = {v.size for v in data.values()}
    if len(lengths) != 1:
        raise ValueError(f"assess: series have different lengths {sorted(lengths)}")
    keys = tuple(keys)
    want_eta = "eta" in keys and "eta" not in data
    missing = [k for k in keys if k not in data and not (k == "eta" and want_eta)]
    if missing:
        raise ValueError(f"assess: requested series missing: {missing}")
    use_ratio = ratio is not None and ratio[0] in data and ratio[1] in data
    if want_eta and not use_ratio:
        raise ValueError(f"assess: 'eta' requested but ratio series {ratio} not available")

    cut_keys = [k for k in keys if k in data]
    if use_ratio:
        cut_keys += [k for k in ratio if k not in cut_keys]
    cuts: dict[str, tuple[int, bool]] = {k: _mser(v, MSER_BATCH, MSER_MAX_FRACTION) for k, v in data.items()}
    start = max((cuts[k][0] for k in cut_keys), default=0)
    if isinstance(min_start, bool) or not isinstance(min_start, (int, np.integer)) or min_start < 0:
        raise ValueError(f"assess: min_start must be a non-negative integer, got {min_start!r}")
    n_all = next(iter(lengths))
    if n_all >= 4 * MSER_BATCH:  # as MSER, a series of fewer than four batches keeps every sample
        start = max(start, min(int(min_start), int(MSER_MAX_FRACTION * n_all)))

    drift_keys = tuple(drift_keys)
    missing = [k for k in drift_keys if k not in data]
    if missing:
        raise ValueError(f"assess: drift series missing: {missing}")
    obs = {
        k: _stats_for(k, v, cuts[k][0], start, rel_err_target, min_samples, min_eff, c, cuts[k][1] and k in cut_keys)
        for k, v in data.items()
    }
    drifting: list[str] = []
    reasons: list[str] = []
    for k in drift_keys:
        d = drift_test(data[k][start:], rel_tol=rel_err_target)
        obs[k] = replace(obs[k], drift=d)
        if d.significant:
            drifting.append(k)
            way = "grows" if d.slope > 0 else "falls"
            reasons.append(
                f"no steady state: {k} {way} by {100 * abs(d.change):.3g} % across the steady part "
                f"(slope {abs(d.z):.3g} standard errors from zero)"
            )

    eta = None
    reasons += [f"{k}: {note}" for k in keys if k in obs for note in obs[k].notes]
    if use_ratio:
        num, den = data[ratio[0]][start:], data[ratio[1]][start:]
        if den.mean() != 0.0:
            eta = ratio_estimate(num, den)
        elif want_eta:
            reasons.append("eta: denominator has zero mean")
        if want_eta and eta is not None and not eta.rel_err <= rel_err_target:
            reasons.append(f"eta: relative error {eta.rel_err:.3g} above target {rel_err_target:g}")
    return SteadyState(obs, int(start), eta, keys, float(rel_err_target), not reasons, tuple(reasons), tuple(drifting))
