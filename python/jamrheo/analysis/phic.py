"""The jamming point phi_c estimated three ways, each with a 1-sigma uncertainty.

(a) ``fluctuation_peak``: the peak of ``sigma_p / p`` versus phi at the lowest rate
    (Figs. 3b, 4).  A parabola is fitted to ``ln(p_std / p)`` over the ``window`` points
    around the largest value (a Gaussian peak in the original variable); phi_c is its
    vertex.  The default window is 3: the spike is sharp and lopsided on the grids a
    sweep affords (real DEM data: a factor 5 over 0.01 in phi), and wider windows drag the
    vertex towards the flatter side.  The error is the vertex error propagated from the parabola's coefficient
    covariance (estimated from the residual scatter, so it needs >= 4 points) combined
    in quadrature with ``spacing / sqrt(12)``, the resolution of the phi grid.  The paper
    notes the spike sits *slightly under* phi_c; no correction is applied.
(b) ``separatrix``: the local slope ``m = d ln p / d ln gamma_hat`` of each isochore at
    its lowest rates (forward difference / straight-line fit over ``n_rates`` rates).
    Below phi_c it tends to 2, above to 0.  For the blended model m > m* below phi_c and
    m < m* above at *every* rate, and m = m* exactly at phi_c, so phi_c is where m crosses
    m* (1/2 Hookean).  The crossing is interpolated linearly between the bracketing
    isochores; the error combines the slope errors (propagated from ``p_err``) with
    ``bracket / sqrt(12)`` for the unknown shape of m(phi) inside the bracket.  Several
    crossings (noise) give their median, with half their spread added in quadrature.
(c) ``joint_fit``: phi_c from the model fit of ``jamrheo.analysis.fitting.fit_pressure``.

``compare`` runs all three; its ``spread`` (half the range of the estimates that ran) is a
method-to-method systematic error, to be read next to each method's own 1-sigma error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .fitting import FitError, fit_pressure
from .table import StateTable

__all__ = ["PhicError", "PhicEstimate", "PhicComparison", "fluctuation_peak", "separatrix", "joint_fit", "compare"]

Array = NDArray[np.float64]


class PhicError(ValueError):
    """phi_c cannot be estimated by a method; ``parameter`` names what is lacking."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


@dataclass(frozen=True)
class PhicEstimate:
    method: str
    value: float | None
    err: float | None
    note: str = ""

    @property
    def ok(self) -> bool:
        return self.value is not None

    def to_dict(self) -> dict[str, float | str | None]:
        return {"method": self.method, "phi_c": self.value, "phi_c_err": self.err, "note": self.note}


def _lowest_rate_rows(t: StateTable, rate: float | None) -> tuple[StateTable, float]:
    r0 = float(np.min(t.rate)) if rate is None else float(rate)
    sel = np.isclose(t.rate, r0, rtol=1e-6, atol=0.0)
    if not np.any(sel):
        raise PhicError("rate", f"no rows at rate {r0:g}")
    return t.select(sel), r0


def fluctuation_peak(table: StateTable, *, rate: float | None = None, window: int = 3) -> PhicEstimate:
    """(a) Vertex of a parabola through ``ln(p_std/p)`` around its maximum at the lowest (or given) rate."""
    t = table.for_mu(None)
    if not t.has("p_std"):
        raise PhicError("p_std", "column with the temporal pressure standard deviation is missing or has NaN")
    if window < 3:
        raise PhicError("window", f"need at least 3 points for a parabola, got {window}")
    t, r0 = _lowest_rate_rows(t, rate)
    order = np.argsort(t.phi)
    phi = t.phi[order]
    if np.unique(phi).size != phi.size:
        raise PhicError("phi", f"repeated volume fractions at rate {r0:g}")
    with np.errstate(divide="ignore"):
        y = np.log(t.p_std[order] / t.p[order])
    if phi.size < 3 or not np.all(np.isfinite(y)):
        raise PhicError("p_std", f"need >= 3 isochores with p_std > 0 at rate {r0:g}, got {phi.size}")
    k = int(np.argmax(y))
    if k == 0 or k == phi.size - 1:
        raise PhicError("phi", f"sigma_p/p is largest at the edge of the phi range ({phi[k]:.4f}): peak not bracketed")
    h = window // 2
    lo, hi = max(0, k - h), min(phi.size, k + h + 1)
    xw, yw = phi[lo:hi] - phi[k], y[lo:hi]
    A = np.column_stack([np.ones_like(xw), xw, xw**2])
    coef, *_ = np.linalg.lstsq(A, yw, rcond=None)
    c0, c1, c2 = coef
    if c2 >= 0:
        raise PhicError("p_std", "ln(sigma_p/p) is not concave around its maximum: no peak to locate")
    xv = -c1 / (2.0 * c2)
    if not (xw[0] <= xv <= xw[-1]):
        raise PhicError("p_std", "fitted peak lies outside the points used: peak shape not resolved")
    spacing = float(np.mean(np.diff(phi[lo:hi])))
    sig_grid = spacing / np.sqrt(12.0)
    dof = xw.size - 3
    if dof > 0:
        s2 = float(np.sum((A @ coef - yw) ** 2) / dof)
        cov = s2 * np.linalg.inv(A.T @ A)
        g = np.array([0.0, -1.0 / (2.0 * c2), c1 / (2.0 * c2**2)])
        sig_fit = float(np.sqrt(g @ cov @ g))
        note = f"parabola through {xw.size} points at rate {r0:g}"
    else:
        sig_fit = 0.0
        note = f"parabola through 3 points at rate {r0:g}: error from grid spacing only"
    err = float(np.hypot(sig_fit, sig_grid))
    return PhicEstimate("fluctuation_peak", float(phi[k] + xv), err, note + "; the spike sits slightly below phi_c")


def separatrix(table: StateTable, *, m_star: float = 0.5, n_rates: int = 2) -> PhicEstimate:
    """(b) Where the low-rate local slope m(phi) crosses m* (see module docstring)."""
    t = table.for_mu(None)
    if n_rates < 2:
        raise PhicError("n_rates", f"need >= 2 rates for a slope, got {n_rates}")
    has_err = t.has("p_err")
    phis, ms, mes, r_used = [], [], [], []
    for _mu, phi, idx in t.isochores():
        if idx.size < 2:
            continue
        use = idx[:n_rates]
        x = np.log(t.rate[use])
        y = np.log(t.p[use])
        xc = x - x.mean()
        sxx = float(np.sum(xc**2))
        m = float(np.sum(xc * (y - y.mean())) / sxx)
        if has_err:
            s = t.p_err[use] / t.p[use]
            me = float(np.sqrt(np.sum((xc / sxx) ** 2 * s**2)))
        else:
            me = 0.0
        phis.append(phi)
        ms.append(m)
        mes.append(me)
        r_used.append(float(t.rate[use[0]]))
    if len(phis) < 2:
        raise PhicError("rate", "need >= 2 isochores with >= 2 rates each")
    phi_a, m_a, me_a = np.array(phis), np.array(ms), np.array(mes)
    d = m_a - m_star
    crossings, errs = [], []
    for i in range(phi_a.size - 1):
        if d[i] > 0 >= d[i + 1]:
            f1, f2, m1, m2 = phi_a[i], phi_a[i + 1], m_a[i], m_a[i + 1]
            frac = (m1 - m_star) / (m1 - m2)
            x = f1 + frac * (f2 - f1)
            # d x / d m1 = (f2 - f1)(m_star - m2)/(m1 - m2)^2 ; d x / d m2 = (f2 - f1)(m1 - m_star)/(m1 - m2)^2
            g1 = (f2 - f1) * (m_star - m2) / (m1 - m2) ** 2
            g2 = (f2 - f1) * (m1 - m_star) / (m1 - m2) ** 2
            sp = np.hypot(g1 * me_a[i], g2 * me_a[i + 1])
            crossings.append(float(x))
            errs.append(float(np.hypot(sp, (f2 - f1) / np.sqrt(12.0))))
    if not crossings:
        side = "above m*" if np.all(d > 0) else "below m*" if np.all(d <= 0) else "not decreasing through m*"
        raise PhicError(
            "phi",
            f"low-rate slopes are all {side}: no separatrix between rate-independent and "
            "gamma^2 isochores inside the phi range",
        )
    rates_note = f"lowest rate {min(r_used):g}" + ("" if len(set(r_used)) == 1 else f"..{max(r_used):g}")
    if len(crossings) == 1:
        return PhicEstimate("separatrix", crossings[0], errs[0], f"slope crosses m* = {m_star:g}; {rates_note}")
    c = np.array(crossings)
    err = float(np.hypot(np.median(errs), 0.5 * (c.max() - c.min())))
    return PhicEstimate(
        "separatrix", float(np.median(c)), err, f"{c.size} crossings of m* (noisy slopes), median taken; {rates_note}"
    )


def joint_fit(table: StateTable, **kwargs: object) -> PhicEstimate:
    """(c) phi_c of the joint pressure-model fit (``jamrheo.analysis.fitting.fit_pressure``)."""
    try:
        r = fit_pressure(table, **kwargs)  # type: ignore[arg-type]
    except FitError as exc:
        raise PhicError(exc.parameter, str(exc).split(": ", 1)[-1]) from None
    return PhicEstimate("joint_fit", r.values["phi_c"], r.errors["phi_c"], f"chi2_red = {r.chi2_red:.3g}")


@dataclass(frozen=True)
class PhicComparison:
    mu: float
    estimates: tuple[PhicEstimate, ...]

    @property
    def spread(self) -> float | None:
        """Half the range of the estimates that ran (a method-to-method systematic error); None if < 2 ran."""
        v = [e.value for e in self.estimates if e.value is not None]
        return 0.5 * (max(v) - min(v)) if len(v) >= 2 else None

    @property
    def mean(self) -> float | None:
        """Unweighted mean of the estimates that ran (None if none did)."""
        v = [e.value for e in self.estimates if e.value is not None]
        return float(np.mean(v)) if v else None

    def to_dict(self) -> dict[str, object]:
        return {
            "mu": self.mu,
            "estimates": [e.to_dict() for e in self.estimates],
            "mean": self.mean,
            "spread": self.spread,
        }

    def by_method(self, method: str) -> PhicEstimate:
        for e in self.estimates:
            if e.method == method:
                return e
        raise KeyError(method)


def compare(table: StateTable, *, m_star: float = 0.5) -> PhicComparison:
    """All three estimates side by side; a method that cannot run gives ``value=None`` and says why."""
    t = table.for_mu(None)
    out = []
    for name, fn in (
        ("fluctuation_peak", lambda: fluctuation_peak(t)),
        ("separatrix", lambda: separatrix(t, m_star=m_star)),
        ("joint_fit", lambda: joint_fit(t)),
    ):
        try:
            out.append(fn())
        except PhicError as exc:
            out.append(PhicEstimate(name, None, None, str(exc)))
    return PhicComparison(mu=float(t.mu[0]), estimates=tuple(out))
