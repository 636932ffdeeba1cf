r"""Enskog kinetic theory of steady simple (uniform) shear of inelastic smooth hard spheres (3D).

The hard-sphere anchor of the soft-sphere DEM below phi_c: as the stiffness goes to infinity
(gamma_hat -> 0) the DEM's ``p / (rho_s d^2 gammadot^2)`` and ``tau / p`` must tend to these
rate-independent numbers.  Plain numpy; every function takes ``phi`` (solid fraction, scalar or
array) and ``e`` (normal restitution coefficient, 0 < e <= 1).  Units: d = rho_s = 1 (so
m = pi/6, n = 6 phi / pi); results are the Bagnold numbers ``p / (rho_s d^2 gammadot^2)`` and
the stress ratio ``tau / p``, independent of the rate.

Notation (Garzo & Dufty 1999): number density n, granular temperature T (energy per degree of
freedom, ``nT`` the kinetic pressure), alpha = e, chi = g(sigma) the contact value of the pair
distribution, sigma = d.  Reduced quantities use the dilute elastic Chapman-Enskog viscosity
and the matching collision frequency:

    eta_0 = (5 / (16 sigma^2)) sqrt(m T / pi),     nu_0 = n T / eta_0 = (16/5) n sigma^2 sqrt(pi T / m).

Radial distribution function at contact
---------------------------------------
* Carnahan & Starling (J. Chem. Phys. 51, 635, 1969):  chi = (1 - phi/2) / (1 - phi)^3.
* Torquato (Phys. Rev. E 51, 3170, 1995), for the dense fluid branch: Carnahan-Starling up to
  freezing phi_f = 0.49, then chi = chi_CS(phi_f) (phi_c - phi_f) / (phi_c - phi) with the
  random-close-packing phi_c = 0.64, diverging at phi_c.

(a) Navier-Stokes: Garzo & Dufty, Phys. Rev. E 59, 5895 (1999), "Dense fluid transport for
inelastic hard spheres", first Sonine approximation, d = 3
-----------------------------------------------------------------------------------------
(Written from the literature as recalled -- the paper's text was not at hand -- and pinned by the
elastic and dilute limits in tests/test_kinetic.py; the Sonine c corrections are the least certain
part and change nothing at e = 0.7, where |c| = 0.0026.)
* Sonine coefficient of the homogeneous cooling state (4th cumulant; c = 2 a_2 of later papers):
      c = 32 (1 - e)(1 - 2 e^2) / (81 - 17 e + 30 e^2 (1 - e)).
* Pressure (equation of state):          p = n T p*,   p* = 1 + 2 (1 + e) phi chi.
* Cooling rate:                          zeta* = zeta / nu_0 = (5/12) chi (1 - e^2) (1 + 3 c / 32).
  (The first-order part zeta_U ~ div u vanishes in simple shear.)
* Shear viscosity eta = eta_0 eta*, kinetic (k) and collisional parts:
      eta* = eta_k* [1 + (4/5) phi chi (1 + e)] + (3/5) kappa*,
      eta_k* = [1 - (2/5)(1 + e)(1 - 3 e) phi chi] / (nu_eta* - zeta*/2),
      nu_eta* = chi [1 - (1/4)(1 - e)^2] (1 - c/64),
  with the bulk viscosity (the "bulk-viscosity-like" collisional-transfer term; div u = 0 in
  shear, so it enters only through (3/5) kappa* in eta*):
      kappa* = (128 / (5 pi)) phi^2 chi (1 + e)(1 - c/32).
  Elastic limit e = 1 (c = 0, zeta* = 0): eta* = (1/chi)(1 + 8 phi chi / 5)^2 + (768 / (25 pi)) phi^2 chi,
  kappa* = (256 / (5 pi)) phi^2 chi, i.e. Enskog's dense-gas viscosity and bulk viscosity in the first
  Sonine approximation (Chapman & Cowling, "The Mathematical Theory of Non-uniform Gases", 3rd ed.,
  ch. 16: eta/eta_0 = b rho [1/(b rho chi) + 4/5 + (4/25)(1 + 12/pi) b rho chi] with b rho = 4 phi,
  without the 1.016 factor of the higher Sonine approximations; kappa = (4/9) n^2 sigma^4 chi sqrt(pi m T)).
* Steady simple shear, u_x = gammadot y: viscous heating balances collisional cooling,
      eta gammadot^2 = (3/2) n T zeta   =>   a*^2 = (gammadot / nu_0)^2 = (3/2) zeta* / eta*,
  then T follows from nu_0 = gammadot / a*, and (with m = pi rho_s sigma^3 / 6, n = 6 phi / (pi sigma^3))
      p / (rho_s sigma^2 gammadot^2) = 25 pi p* / (9216 phi a*^2),     tau / p = eta* a* / p*.
  This is the classical route (e.g. Lun, Savage, Jeffrey & Chepurniy, J. Fluid Mech. 140, 223, 1984
  at small inelasticity); it is a Newtonian closure, exact only as a* -> 0 (e -> 1).

(b) Non-Newtonian Grad (13-moment) solution of uniform shear flow
-----------------------------------------------------------------
At finite inelasticity the steady reduced shear rate a* is O(1), and the steady state of USF is
not the Chapman-Enskog state (in steady USF the temperature does not cool, so the -zeta*/2 of
eta_k*, which comes from the time derivative of T in the Chapman-Enskog reference, is absent;
and the kinetic pressure tensor is anisotropic at O(a*^2)).  Grad's distribution
f = f_M [1 + (m / (2 n T^2)) Pi_ij V_i V_j] (Pi the traceless kinetic pressure tensor) in the
moment equations of the kinetic pressure tensor P^k gives, in steady USF,

    a_ik P^k_kj + a_jk P^k_ki = Lambda_ij     (a_ij = a delta_ix delta_jy, a = gammadot).

* Dilute (Boltzmann) limit, collisional moment linear in Pi (Grad's approximation as used for USF by
  Garzo, Santos and co-workers, e.g. Santos, Garzo & Dufty, Phys. Rev. E 69, 061303, 2004; the moment
  method for Enskog USF goes back to Lutsko, Phys. Rev. Lett. 78, 243, 1997; the papers' text was not
  at hand here, the collision integrals are the GD99 ones above and the result is checked against the
  issue's 0.0214 / phi):  Lambda_ij = -nu_eta Pi_ij - zeta p delta_ij, hence
      P_yy = p (1 - zeta*/nu_eta*),   P_xy = -a P_yy / nu_eta,   a*^2 = (3/2) zeta* nu_eta*^2 / (nu_eta* - zeta*),
  which at e = 0.7 gives p / (rho_s d^2 gammadot^2) = 0.02140 / phi as phi -> 0 (the issue's check value
  0.0214 / phi; Navier-Stokes gives 0.0307 / phi there), tau / p = 0.505 (NS: 0.605).
* Dense (Enskog) extension used here -- this module's own closure, not a transcription of a
  published dense Grad solution (it could not be checked against Garzo's tables, so treat it as
  "Grad-type", not as "the" Enskog-Grad solution):
    - the collisional moment keeps the terms linear in Pi and in a whose coefficients are those
      that make its Navier-Stokes limit the Garzo-Dufty one above:
          Lambda_xy = -nu_eta Pi^k_xy - a n T lambda,   lambda = -(2/5)(1 + e)(1 - 3e) phi chi;
    - collisional transfer of momentum, P^c_xy = (4/5)(1 + e) phi chi P^k_xy - (3/5) kappa a, and
      P^c_ii = 2 (1 + e) phi chi n T (so p = n T p* as in NS);
    - the energy balance is exact: -a (P^k_xy + P^c_xy) = (3/2) n T zeta (zeta as in (a)); the part
      -2 a P^c_xy of the trace of Lambda (the collisional-transfer share of the viscous heating) is put
      isotropically on the diagonal: Lambda_yy = -nu_eta Pi^k_yy - zeta n T - (2/3) a P^c_xy (this share,
      ``yy_share`` = 1/3, is the closure's one free choice; 0 and 1/2 bracket it and give its uncertainty).
  With x = -P^k_xy/(nT), s = -P^c_xy/(nT) = (4/5)(1 + e) phi chi x + (3/5) kappa* a*:
      P^k_yy/(nT) = 1 - zeta*/nu_eta* + (2/3) a* s / nu_eta*,   x = a* (P^k_yy/(nT) + lambda) / nu_eta*,
      a* (x + s) = (3/2) zeta*,
  solved for a* (bisection); then p / (rho_s d^2 gammadot^2) = 25 pi p* / (9216 phi a*^2) and
  tau / p = (x + s) / p*.  It reduces exactly to the dilute Grad solution as phi -> 0 and to the
  Chapman-Cowling elastic Enskog viscosity as e -> 1 (a* -> 0, where the -zeta*/2 difference vanishes).

Known limits of Enskog theory itself: it assumes molecular chaos with the equilibrium contact value
chi; a sheared inelastic fluid has more pairs at contact than Carnahan-Starling says as it nears
freezing (phi_f ~ 0.49), and at phi >~ 0.5 velocity correlations reduce the dissipation (see e.g.
Mitarai & Nakanishi, Phys. Rev. Lett. 94, 128001, 2005; Lois, Lemaitre & Carlson, Phys. Rev. E 72,
051303, 2005).  docs/stability.md ("Hard-sphere limit") compares this module with the DEM.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "chi_carnahan_starling",
    "chi_torquato",
    "sonine_c",
    "gd99_coefficients",
    "ns_shear",
    "grad_shear",
    "dilute_grad_shear",
    "bagnold_from_reduced_rate",
    "elastic_enskog_viscosity",
]

PHI_FREEZE = 0.49
PHI_RCP = 0.64


def _chi_fn(chi: str):
    if chi in ("cs", "carnahan-starling"):
        return chi_carnahan_starling
    if chi == "torquato":
        return chi_torquato
    raise ValueError(f"chi must be 'cs' or 'torquato', not {chi!r}")


def chi_carnahan_starling(phi):
    """Contact value of g(r) from the Carnahan-Starling equation of state: (1 - phi/2)/(1 - phi)^3."""
    phi = np.asarray(phi, dtype=float)
    return (1.0 - 0.5 * phi) / (1.0 - phi) ** 3


def chi_torquato(phi, phi_f: float = PHI_FREEZE, phi_c: float = PHI_RCP):
    """Torquato (1995): Carnahan-Starling below freezing phi_f, then a pole at random close packing phi_c."""
    phi = np.asarray(phi, dtype=float)
    dense = chi_carnahan_starling(phi_f) * (phi_c - phi_f) / (phi_c - phi)
    return np.where(phi < phi_f, chi_carnahan_starling(phi), dense)


def sonine_c(e):
    """Garzo-Dufty (1999) Sonine coefficient c of the homogeneous cooling state, d = 3 (c = 2 a_2)."""
    e = np.asarray(e, dtype=float)
    return 32.0 * (1.0 - e) * (1.0 - 2.0 * e**2) / (81.0 - 17.0 * e + 30.0 * e**2 * (1.0 - e))


def gd99_coefficients(phi, e, chi: str = "cs", sonine: bool = True) -> dict[str, np.ndarray]:
    """The Garzo-Dufty (1999) reduced coefficients at (phi, e): p*, zeta*, nu_eta*, eta_k*, kappa*, eta*, c, chi.

    ``sonine=False`` sets c = 0 (Maxwellian reference; at e = 0.7, |c| < 0.003 and the effect is < 0.1 %).
    """
    phi = np.asarray(phi, dtype=float)
    e = np.asarray(e, dtype=float)
    g = _chi_fn(chi)(phi)
    c = sonine_c(e) if sonine else np.zeros_like(e)
    p_star = 1.0 + 2.0 * (1.0 + e) * phi * g
    zeta = (5.0 / 12.0) * g * (1.0 - e**2) * (1.0 + 3.0 * c / 32.0)
    nu_eta = g * (1.0 - 0.25 * (1.0 - e) ** 2) * (1.0 - c / 64.0)
    kinetic_num = 1.0 - 0.4 * (1.0 + e) * (1.0 - 3.0 * e) * phi * g
    eta_k = kinetic_num / (nu_eta - 0.5 * zeta)
    kappa = (128.0 / (5.0 * np.pi)) * phi**2 * g * (1.0 + e) * (1.0 - c / 32.0)
    eta = eta_k * (1.0 + 0.8 * phi * g * (1.0 + e)) + 0.6 * kappa
    return {
        "chi": g,
        "c": c,
        "p_star": p_star,
        "zeta_star": zeta,
        "nu_eta_star": nu_eta,
        "eta_k_star": eta_k,
        "kappa_star": kappa,
        "eta_star": eta,
        "lambda": -0.4 * (1.0 + e) * (1.0 - 3.0 * e) * phi * g,
    }


def bagnold_from_reduced_rate(phi, p_star, a_star):
    """p / (rho_s sigma^2 gammadot^2) from p = n T p* and a* = gammadot / nu_0: 25 pi p* / (9216 phi a*^2)."""
    phi = np.asarray(phi, dtype=float)
    return 25.0 * np.pi * np.asarray(p_star) / (9216.0 * phi * np.asarray(a_star) ** 2)


def elastic_enskog_viscosity(phi, chi: str = "cs"):
    """Enskog's elastic shear viscosity over eta_0 in Chapman & Cowling's form, first Sonine approximation."""
    phi = np.asarray(phi, dtype=float)
    g = _chi_fn(chi)(phi)
    b_rho = 4.0 * phi
    return b_rho * (1.0 / (b_rho * g) + 0.8 + (4.0 / 25.0) * (1.0 + 12.0 / np.pi) * b_rho * g)


def ns_shear(phi, e, chi: str = "cs", sonine: bool = True) -> dict[str, np.ndarray]:
    """Navier-Stokes (Garzo-Dufty 1999) steady simple shear: Bagnold p, tau/p, a*, T and the balance residual.

    Returns ``p_bagnold`` = p/(rho_s d^2 gammadot^2), ``tau_over_p``, ``a_star`` = gammadot/nu_0,
    ``t_bagnold`` = T/(m d^2 gammadot^2) and ``balance`` = (viscous heating - cooling)/cooling (0 by
    construction; the tests recompute it from the dimensional quantities).
    """
    k = gd99_coefficients(phi, e, chi=chi, sonine=sonine)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.sqrt(1.5 * k["zeta_star"] / k["eta_star"])
        pb = bagnold_from_reduced_rate(phi, k["p_star"], a)
        return {
            **k,
            "a_star": a,
            "p_bagnold": pb,
            "tau_over_p": k["eta_star"] * a / k["p_star"],
            "t_bagnold": pb / (np.asarray(phi) * k["p_star"]),  # T/(m d^2 gammadot^2), n m = rho_s phi
        }


def _grad_residual(a, k, w=1.0 / 3.0):
    """Energy-balance residual of the Grad-type closure at reduced shear rate a (see the module docstring).

    ``w`` is the share of the collisional-transfer heating -2 a P^c_xy put on Lambda_yy (1/3: isotropic).
    """
    g1 = 0.8 * (k["p_star"] - 1.0) / 2.0  # (4/5)(1+e) phi chi
    nu, zeta, lam, kap = k["nu_eta_star"], k["zeta_star"], k["lambda"], k["kappa_star"]
    # x = a (pyy + lam)/nu, pyy = 1 - zeta/nu + (2/3) a s/nu, s = g1 x + (3/5) kap a: linear in x for fixed a
    #   x = a/nu (1 - zeta/nu + lam) + 2 w a^2/nu^2 (g1 x + 0.6 kap a)
    #   x (1 - 2 w a^2 g1/nu^2) = a/nu (1 - zeta/nu + lam) + 1.2 w kap a^3/nu^2
    x = (a / nu * (1.0 - zeta / nu + lam) + 1.2 * w * kap * a**3 / nu**2) / (1.0 - 2.0 * w * a**2 * g1 / nu**2)
    s = g1 * x + 0.6 * kap * a
    pyy = 1.0 - zeta / nu + 2.0 * w * a * s / nu
    return a * (x + s) - 1.5 * zeta, x, s, pyy


def grad_shear(phi, e, chi: str = "cs", sonine: bool = True, yy_share: float = 1.0 / 3.0) -> dict[str, np.ndarray]:
    """Grad-type (non-Newtonian) steady uniform shear flow of the Enskog equation (module docstring, part b).

    ``yy_share`` (0 <= w <= 1/2) is the closure's one free choice: the share of the collisional-transfer
    heating on the yy (gradient) moment; 1/3 (isotropic) is the default, 0 and 1/2 bracket it (at e = 0.7
    they move p/gammadot^2 by -7 % / +3 % at phi = 0.2 and -2 % / +1 % at phi = 0.45).

    Returns ``p_bagnold``, ``tau_over_p``, ``a_star``, ``pyy_over_nT`` (the kinetic normal stress
    anisotropy) and the GD99 coefficients it used.  Elastic input (e = 1) gives a* = 0 (no steady state:
    p_bagnold = inf).
    """
    phi_b, e_b = np.broadcast_arrays(np.asarray(phi, dtype=float), np.asarray(e, dtype=float))
    k = gd99_coefficients(phi_b, e_b, chi=chi, sonine=sonine)
    lo = np.zeros_like(phi_b)
    # the root is below the dilute-style bound where the denominator of x stays positive
    if not 0.0 <= yy_share <= 0.5:
        raise ValueError(f"yy_share must lie in [0, 1/2], not {yy_share!r}")
    g1 = 0.4 * (k["p_star"] - 1.0)
    wg = 2.0 * yy_share * g1
    hi = np.where(wg > 0, 0.999 * k["nu_eta_star"] / np.sqrt(np.maximum(wg, 1e-300)), 10.0)
    hi = np.minimum(hi, 10.0 * (1.0 + k["nu_eta_star"]))
    f_hi = _grad_residual(hi, k, yy_share)[0]
    if np.any((f_hi < 0) & (e_b < 1)):
        raise ValueError("grad_shear: no root bracketed (closure outside its range)")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        f = _grad_residual(mid, k, yy_share)[0]
        lo = np.where(f < 0, mid, lo)
        hi = np.where(f < 0, hi, mid)
    a = 0.5 * (lo + hi)
    _, x, s, pyy = _grad_residual(a, k, yy_share)
    with np.errstate(divide="ignore", invalid="ignore"):
        return {
            **k,
            "a_star": a,
            "p_bagnold": bagnold_from_reduced_rate(phi_b, k["p_star"], a),
            "tau_over_p": (x + s) / k["p_star"],
            "pyy_over_nT": pyy,
            "kinetic_shear_over_nT": x,
            "collisional_shear_over_nT": s,
        }


def dilute_grad_shear(e, sonine: bool = True) -> dict[str, float]:
    """The phi -> 0 Grad solution in closed form: ``phi_p_bagnold`` = phi p/(rho_s d^2 gammadot^2), tau/p, a*."""
    e = float(e)
    c = float(sonine_c(e)) if sonine else 0.0
    zeta = (5.0 / 12.0) * (1.0 - e**2) * (1.0 + 3.0 * c / 32.0)
    nu = (1.0 - 0.25 * (1.0 - e) ** 2) * (1.0 - c / 64.0)
    a2 = 1.5 * zeta * nu**2 / (nu - zeta)
    a = float(np.sqrt(a2))
    return {
        "a_star": a,
        "phi_p_bagnold": 25.0 * np.pi / (9216.0 * a2),
        "tau_over_p": a * (1.0 - zeta / nu) / nu,
        "pyy_over_p": 1.0 - zeta / nu,
    }
