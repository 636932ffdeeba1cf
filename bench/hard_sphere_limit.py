"""The hard-sphere limit below phi_c: DEM p/gamma_hat^2 and tau/p at mu = 0 against Enskog kinetic theory.

``python bench/hard_sphere_limit.py run [--catalog /tmp/hard_sphere_limit/runs.sqlite]`` runs the DEM
points through the sweep catalog (``jamrheo.sweep.grid`` + ``run_sweep``, ``workers=1``; resumable:
rerun the same command after a kill).  ``python bench/hard_sphere_limit.py report`` reads the catalog,
writes its CSV export ``bench/results/hard_sphere_limit.csv``, the comparison
``bench/results/hard_sphere_limit.{txt,json}`` and the figure ``docs/figures/hard_sphere_limit.png``.
``report --from-csv`` rebuilds the comparison from the committed CSV alone (no catalog needed).

Points (frictionless, e = 0.7, Hookean, dt = t_c/50, rel_err 2 %, min strain 2):

* N = 2000, seeds 1 and 2, phi in {0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.45}, gamma_hat = 1e-2 (cap 20 strains)
  and 1e-3 (cap 12 strains);
* N = 2000, seeds 1 and 2, gamma_hat = 3.2e-4 at phi in {0.05, 0.1, 0.15, 0.2, 0.3, 0.45} (min 6, cap 15) and
  1e-4 at phi in {0.3, 0.45} only (min 6, cap 10 strains, 240 s wall each): what the 25 core-minute budget
  allows.  (A first try at 1e-4 with a 5-strain cap was still cooling from the start at strain 5 and is left
  out of the comparison: at low rate the start is hot, the initial overlaps' energy, and takes ~3 strains.)
* N = 500, seeds 1 and 2, phi in {0.05, 0.1, 0.15, 0.2, 0.3, 0.45} at gamma_hat = 1e-2 and 1e-3: a smaller
  box, which kinetic theory says may stay homogeneous where N = 2000 clusters, and the finite-size check;
* N = 4000, seeds 1 and 2, phi in {0.1, 0.2, 0.3, 0.45} at gamma_hat = 1e-2 (cap 20 strains): the larger box.

The catalog is a scratch file (default under /tmp); the repository keeps the CSV export and the
analysis output.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
FIGURE = ROOT / "docs" / "figures" / "hard_sphere_limit.png"
DEFAULT_CATALOG = Path("/tmp/hard_sphere_limit/runs.sqlite")
PHIS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.45)
PHIS_LOW_RATE = (0.05, 0.1, 0.15, 0.2, 0.3, 0.45)
PHIS_VERY_LOW_RATE = (0.3, 0.45)
PHIS_SMALL = (0.05, 0.1, 0.15, 0.2, 0.3, 0.45)
PHIS_BIG = (0.1, 0.2, 0.3, 0.45)
SEEDS = (1, 2)
E = 0.7
CUTS = (
    "gamma_hat = 1e-4 only at phi = 0.3, 0.45 (cap 10 strains / 240 s wall), 3.2e-4 at 0.05-0.45 (cap 15); "
    "1e-3 capped at 12 strains (N = 2000), 1e-2 at 20; 2 seeds everywhere; N = 4000 only at 1e-2"
)


def points() -> list[Any]:
    from jamrheo.config import RunControl
    from jamrheo.sweep import grid

    ctl = {"rel_err": 0.02, "min_strain": 2.0}
    common = {"mu": 0.0, "e": E, "contact": "hooke", "seed": SEEDS}
    pts = []
    pts += grid(PHIS, [1e-2], n=2000, control=RunControl(max_strain=20.0, **ctl), **common)
    pts += grid(PHIS_SMALL, [1e-2, 1e-3], n=500, control=RunControl(max_strain=20.0, **ctl), **common)
    pts += grid(PHIS, [1e-3], n=2000, control=RunControl(max_strain=12.0, **ctl), **common)
    pts += grid(PHIS_BIG, [1e-2], n=4000, control=RunControl(max_strain=20.0, **ctl), **common)
    low = {"rel_err": 0.02, "min_strain": 6.0}
    pts += grid(PHIS_LOW_RATE, [3.2e-4], n=2000, control=RunControl(max_strain=15.0, **low), **common)
    pts += grid(
        PHIS_VERY_LOW_RATE, [1e-4], n=2000, control=RunControl(max_strain=10.0, max_wall_s=240.0, **low), **common
    )
    return pts


def cmd_run(args: argparse.Namespace) -> None:
    from jamrheo.sweep import run_sweep

    cat = Path(args.catalog)
    cat.parent.mkdir(parents=True, exist_ok=True)
    pts = points()
    t0 = time.time()

    def on_row(row: dict[str, Any]) -> None:
        print(
            f"[{time.time() - t0:7.1f} s] n={row.get('n')} phi={row.get('phi')} rate={row.get('rate')} "
            f"seed={row.get('seed')} status={row.get('status')} p={row.get('p')} cpu_s={row.get('cpu_s')}",
            flush=True,
        )

    run_sweep(pts, cat, workers=1, on_row=on_row)
    print(f"done: {len(pts)} points in {time.time() - t0:.0f} s wall", flush=True)


# ----- reading the DEM results ---------------------------------------------------------------

CSV_FIELDS = (
    "n",
    "phi",
    "rate",
    "seed",
    "status",
    "p",
    "p_err",
    "tau",
    "tau_err",
    "eta",
    "eta_err",
    "z",
    "ke_fluct",
    "ke_fluct_err",
    "sigma_p_over_p",
    "p_tau_int_strain",
    "mean_overlap",
    "strain",
    "converged",
    "clustering_index",
    "banding_index",
    "q6",
    "homogeneous",
    "warnings",
    "cpu_s",
    "max_strain",
    "window_from_strain",
    "p_win",
    "p_win_err",
    "tau_win",
    "tau_win_err",
    "eta_win",
    "eta_win_err",
    "p_drift",
    "in_plan",
    "key",
)
#: The comparison re-averages each run's p and tau series over its second half (and past the run's own
#: transient cut): at low rate the start is hot and cools over ~3 strains, longer than the cut finds.
WINDOW_FRACTION = 0.5
N_BLOCKS = 5


def windowed(series: dict[str, np.ndarray], transient: float) -> dict[str, float]:
    """Means and block standard errors (N_BLOCKS blocks) of p, tau and tau/p over the late window."""
    st = series["strain"]
    start = max(float(transient or 0.0), WINDOW_FRACTION * float(st[-1]))
    sel = st >= start
    out: dict[str, float] = {"window_from_strain": start}
    blocks = {}
    for name in ("p", "tau"):
        x = series[name][sel]
        b = np.array([blk.mean() for blk in np.array_split(x, N_BLOCKS)])
        blocks[name] = b
        out[f"{name}_win"] = float(x.mean())
        out[f"{name}_win_err"] = float(b.std(ddof=1) / np.sqrt(N_BLOCKS))
    # drift: a monotonic rise through the blocks (chance 1/120 for noise), as last over first block - 1
    b = blocks["p"]
    out["p_drift"] = float(b[-1] / b[0] - 1.0) if np.all(np.diff(b) > 0) else 0.0
    r = blocks["tau"] / blocks["p"]
    out["eta_win"] = out["tau_win"] / out["p_win"]
    out["eta_win_err"] = float(r.std(ddof=1) / np.sqrt(N_BLOCKS))
    return out


def rows_from_catalog(path: Path) -> list[dict[str, Any]]:
    from jamrheo.catalog import Catalog

    out = []
    plan = {p.key for p in points()}
    with Catalog(path) as cat:
        for r in cat.rows(status=None):
            cfg = json.loads(r["config"])
            ctl = json.loads(r["control"])
            s = json.loads(r["summary"]) if r.get("summary") else {}
            row = {
                "n": cfg["n"],
                "phi": cfg["phi"],
                "rate": cfg["rate"],
                "seed": cfg["seed"],
                "status": r["status"],
                "max_strain": ctl["max_strain"],
                "key": r["key"],
                "cpu_s": r.get("cpu_s"),
            }
            for k in CSV_FIELDS:
                if k not in row:
                    row[k] = s.get(k)
            row["warnings"] = " | ".join(s.get("warnings") or [])
            row["in_plan"] = r["key"] in plan
            if r["status"] == "done":
                row.update(windowed(cat.series(r["key"]), s.get("transient_strain")))
            out.append(row)
    out.sort(key=lambda r: (r["n"], -r["rate"], r["phi"], r["seed"]))
    return out


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in CSV_FIELDS})


def rows_from_csv(path: Path) -> list[dict[str, Any]]:
    def conv(k: str, v: str) -> Any:
        if v == "" or v == "None":
            return None
        if k in ("n", "seed"):
            return int(v)
        if k in ("status", "warnings", "key"):
            return v
        if k in ("converged", "homogeneous", "in_plan"):
            return v == "True"
        return float(v)

    with open(path, newline="") as f:
        return [{k: conv(k, v) for k, v in r.items()} for r in csv.DictReader(f)]


# ----- the comparison --------------------------------------------------------------------------

MASS = np.pi / 6.0  # d = rho_s = 1
#: Markers of slow, large fluctuations (clusters forming and dissolving): the stopping rule found no
#: steady state because the p series does not decorrelate, not merely because its error is above target.
SLOW_MARKERS = ("no uncorrelated level", "effective samples", "transient cut hit the search limit")
#: A run that hit its cap with p rising through all blocks of its late window, by more than this fraction,
#: is still heating:
#: at low phi and gamma_hat >= 1e-3 the start is cold (no fluctuations; collisions only from the mean shear).
HEATING_DRIFT = 0.04
#: z-clustering index (single final snapshot, 8 bins; chi-square noise ~ +-50 %) over the equilibrium
#: hard-sphere S(0): noted above this, not counted as an edge (a sheared inelastic fluid has S(k -> 0) above
#: equilibrium, and one snapshot is noisy; jamrheo's own check warns at an absolute 4, a slab).
CLUSTER_EDGE = 4.0


def s0_carnahan_starling(phi: float) -> float:
    """Long-wavelength structure factor S(0) of the equilibrium hard-sphere fluid (Carnahan-Starling)."""
    return (1.0 - phi) ** 4 / (1.0 + 2.0 * phi) ** 2


def _mean_err(x: np.ndarray, xe: np.ndarray) -> tuple[float, float, float, float]:
    """Seed mean; quoted error = max(seed scatter SE, in-run blocking SE of the mean); both parts."""
    m = float(np.mean(x))
    seed = float(np.std(x, ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")
    run = float(np.sqrt(np.sum(np.asarray(xe) ** 2)) / len(x))
    return m, float(np.nanmax([seed, run])), seed, run


def aggregate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    from jamrheo.analysis import kinetic as kt

    groups: dict[tuple[int, float, float], list[dict[str, Any]]] = {}
    for r in rows:
        if r["status"] == "done" and r["in_plan"]:
            groups.setdefault((r["n"], r["phi"], r["rate"]), []).append(r)
    out = []
    for (n, phi, rate), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], -kv[0][1] * 0, kv[0][1], -kv[0][2])):
        p = np.array([r["p_win"] for r in rs])
        pb = p / rate**2
        pbe = np.array([r["p_win_err"] for r in rs]) / rate**2
        eta = np.array([r["eta_win"] for r in rs])
        etae = np.array([r["eta_win_err"] for r in rs])
        temp = np.array([2.0 / 3.0 * r["ke_fluct"] for r in rs])
        tb = temp / (MASS * rate**2)
        tbe = np.array([2.0 / 3.0 * r["ke_fluct_err"] for r in rs]) / (MASS * rate**2)
        nd = 6.0 * phi / np.pi
        p_run = np.array([r["p"] for r in rs])  # T is only in the run's summary: pair it with the run's own p
        chi_eff = (p_run / (nd * temp) - 1.0) / (2.0 * (1.0 + E) * phi)
        g = kt.grad_shear(phi, E)
        ns = kt.ns_shear(phi, E)
        gt = kt.grad_shear(phi, E, chi="torquato")
        g_lo, g_hi = kt.grad_shear(phi, E, yy_share=0.0), kt.grad_shear(phi, E, yy_share=0.5)
        pb_m, pb_e, pb_seed, pb_run = _mean_err(pb, pbe)
        eta_m, eta_e, _, _ = _mean_err(eta, etae)
        tb_m, tb_e, _, _ = _mean_err(tb, tbe)
        clus = max(r["clustering_index"] for r in rs) / s0_carnahan_starling(phi)
        tau_int = max(r["p_tau_int_strain"] for r in rs)
        converged = all(r["converged"] for r in rs)
        n_slow = sum(any(m in (r["warnings"] or "") for m in SLOW_MARKERS) for r in rs)
        n_heat = sum(r["p_drift"] > HEATING_DRIFT and not r["converged"] for r in rs)
        homogeneous = n_slow == 0 and n_heat == 0 and all(r["homogeneous"] for r in rs)
        if n_heat:
            flow = f"NOT STEADY: still heating from the cold start ({n_heat}/{len(rs)} seeds: p rising)"
        elif n_slow:
            flow = f"UNSETTLED: p never decorrelates within the cap ({n_slow}/{len(rs)} seeds)"
        elif not all(r["homogeneous"] for r in rs):
            flow = "INHOMOGENEOUS: jamrheo's homogeneity check warns"
        elif not converged:
            flow = "homogeneous (error above target at the cap)"
        else:
            flow = "homogeneous"
        if clus >= CLUSTER_EDGE:
            flow += f"; z-index {clus:.0f} x S_CS(0)"
        # the two sides of the energy balance at the DEM's own state: heating tau*gammadot against Enskog's
        # cooling (3/2) n T zeta(chi) at the measured T, with chi from Carnahan-Starling and chi_eff
        m_heat = np.array([r["tau"] * rate for r in rs])  # the run's own averages, as T is
        nu0 = 16.0 / 5.0 * nd * np.sqrt(np.pi * temp / MASS)
        zeta_chi1 = (5.0 / 12.0) * (1.0 - E**2) * (1.0 + 3.0 * float(kt.sonine_c(E)) / 32.0) * nu0
        d_cs = m_heat / (1.5 * nd * temp * zeta_chi1 * float(kt.chi_carnahan_starling(phi)))
        d_eff = m_heat / (1.5 * nd * temp * zeta_chi1 * chi_eff)
        out.append(
            {
                "n": n,
                "phi": phi,
                "rate": rate,
                "seeds": len(rs),
                "p_bagnold": pb_m,
                "p_bagnold_err": pb_e,
                "p_bagnold_seed_se": pb_seed,
                "p_bagnold_run_se": pb_run,
                "p_bagnold_stopping_rule_average": float(np.mean(p_run)) / rate**2,
                "tau_over_p": eta_m,
                "tau_over_p_err": eta_e,
                "t_bagnold": tb_m,
                "t_bagnold_err": tb_e,
                "chi_eff": float(np.mean(chi_eff)),
                "chi_cs": float(kt.chi_carnahan_starling(phi)),
                "grad_p_bagnold": float(g["p_bagnold"]),
                "grad_tau_over_p": float(g["tau_over_p"]),
                "grad_t_bagnold": float(g["p_bagnold"] / (phi * g["p_star"])),
                "grad_torquato_p_bagnold": float(gt["p_bagnold"]),
                "grad_p_bagnold_range": [float(g_lo["p_bagnold"]), float(g_hi["p_bagnold"])],
                "grad_tau_over_p_range": [float(g_lo["tau_over_p"]), float(g_hi["tau_over_p"])],
                "ns_p_bagnold": float(ns["p_bagnold"]),
                "ns_tau_over_p": float(ns["tau_over_p"]),
                "ns_t_bagnold": float(ns["t_bagnold"]),
                "p_over_grad": pb_m / float(g["p_bagnold"]),
                "p_over_grad_err": pb_e / float(g["p_bagnold"]),
                "eta_over_grad": eta_m / float(g["tau_over_p"]),
                "p_over_ns": pb_m / float(ns["p_bagnold"]),
                "max_clustering_over_s0": clus,
                "max_p_tau_int_strain": tau_int,
                "mean_sigma_p_over_p": float(np.mean([r["sigma_p_over_p"] for r in rs])),
                "mean_strain": float(np.mean([r["strain"] for r in rs])),
                "max_strain_cap": max(r["max_strain"] for r in rs),
                "mean_overlap": float(np.mean([r["mean_overlap"] for r in rs])),
                "dissipation_over_enskog_cs": float(np.mean(d_cs)),
                "dissipation_over_enskog_chi_eff": float(np.mean(d_eff)),
                "converged": converged,
                "homogeneous_steady": homogeneous,
                "flow": flow,
                "cpu_s": float(sum(r["cpu_s"] or 0.0 for r in rs)),
            }
        )
    return out


def _fmt(x: float, e: float) -> str:
    return f"{x:.4f} +- {e:.4f}" if x < 10 else f"{x:.1f} +- {e:.1f}"


def table_text(agg: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    lines = [
        "# python bench/hard_sphere_limit.py report",
        f"# {meta['machine']}",
        f"# jamrheo {meta['package_version']}, engine {meta['engine_version']}, commit {meta['commit']}",
        "# mu = 0, e = 0.7, Hookean, dt = t_c/50, rel_err 2 %, min strain 2; 2 seeds; d = rho_s = k_n = 1",
        f"# DEM cost: {meta['cpu_s_total'] / 60:.1f} core-minutes in {meta['points']} runs; cut: {CUTS}",
        "# p_b = p / gamma_hat^2 = p / (rho_s d^2 gammadot^2); T_b = T / (m d^2 gammadot^2), T = (2/3) <KE'> per particle",
        "# DEM p_b, tau/p: seed means over each run's second half (past its transient cut), 5-block errors;",
        "#   (run) = the stopping rule's own average, which at low rate keeps some of the hot start",
        "# errors: max(seed-scatter SE of the 2-seed mean, in-run blocking SE); theory: Enskog + Carnahan-Starling chi",
        "# T_b, chi_eff, D/D_E: from the runs' own averages (T is not in the stored series)",
        "# Grad = this package's Grad-type USF closure (kinetic.grad_shear; its closure choice moves it by <= 7 %),",
        "#   NS = Garzo-Dufty 1999 + energy balance; DEM/Grad is the ratio of p_b",
        "# chi_eff = (p/(nT) - 1)/(2(1+e)phi): the DEM's contact value through the Enskog equation of state",
        "# D/D_E = tau gammadot / Enskog cooling (3/2) n T zeta at the DEM's measured T (chi_CS; chi_eff)",
        "# NOT STEADY: p still rising at the cap (cold start); UNSETTLED: p never decorrelates within the cap",
        "#   z-index noted above 4 S_CS(0)",
        "",
        f"{'N':>5} {'phi':>5} {'rate':>7} | {'DEM p_b':>17} {'(run)':>7} {'Grad':>7} {'NS':>7} {'DEM/Grad':>8} | "
        f"{'DEM tau/p':>16} {'Grad':>6} {'NS':>6} | {'DEM T_b':>8} {'Grad':>7} | {'chi_eff':>7} {'chi_CS':>6} | "
        f"{'D/D_E cs':>8} {'eff':>5} | {'clus/S0':>7} {'strain':>6} flow",
    ]
    for a in agg:
        lines.append(
            f"{a['n']:>5} {a['phi']:>5.2f} {a['rate']:>7.1e} | {_fmt(a['p_bagnold'], a['p_bagnold_err']):>17} "
            f"{a['p_bagnold_stopping_rule_average']:>7.4f} "
            f"{a['grad_p_bagnold']:>7.4f} {a['ns_p_bagnold']:>7.4f} {a['p_over_grad']:>8.3f} | "
            f"{_fmt(a['tau_over_p'], a['tau_over_p_err']):>16} {a['grad_tau_over_p']:>6.3f} {a['ns_tau_over_p']:>6.3f} | "
            f"{a['t_bagnold']:>8.4f} {a['grad_t_bagnold']:>7.4f} | {a['chi_eff']:>7.3f} {a['chi_cs']:>6.3f} | "
            f"{a['dissipation_over_enskog_cs']:>8.3f} {a['dissipation_over_enskog_chi_eff']:>5.3f} | "
            f"{a['max_clustering_over_s0']:>7.2f} {a['mean_strain']:>6.1f} {a['flow']}"
        )
    return "\n".join(lines) + "\n"


def figure(agg: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jamrheo.analysis import kinetic as kt

    phi = np.linspace(0.01, 0.55, 300)
    g, ns, gt = kt.grad_shear(phi, E), kt.ns_shear(phi, E), kt.grad_shear(phi, E, chi="torquato")
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axs[0]
    glo, ghi = kt.grad_shear(phi, E, yy_share=0.0), kt.grad_shear(phi, E, yy_share=0.5)
    ax.fill_between(phi, phi * glo["p_bagnold"], phi * ghi["p_bagnold"], color="0.85", lw=0)
    axs[1].fill_between(phi, glo["tau_over_p"], ghi["tau_over_p"], color="0.85", lw=0)
    axs[2].fill_between(phi, glo["p_bagnold"] / g["p_bagnold"], ghi["p_bagnold"] / g["p_bagnold"], color="0.85", lw=0)
    axs[2].plot(phi, ns["p_bagnold"] / g["p_bagnold"], "k--", lw=0.8)
    ax.plot(phi, phi * g["p_bagnold"], "k-", label="Enskog, Grad-type USF (CS; band: closure choice)")
    ax.plot(phi, phi * gt["p_bagnold"], "k:", label="Enskog, Grad-type USF (Torquato)")
    ax.plot(phi, phi * ns["p_bagnold"], "k--", label="Enskog, Navier-Stokes (GD99)")
    ax.axhline(0.0214, color="0.6", lw=0.8)
    axs[1].plot(phi, g["tau_over_p"], "k-")
    axs[1].plot(phi, ns["tau_over_p"], "k--")
    axs[2].axhline(1.0, color="k", lw=0.8)
    styles = {
        (2000, 1e-2): ("C3", "o"),
        (2000, 1e-3): ("C0", "s"),
        (2000, 3.2e-4): ("C9", "p"),
        (2000, 1e-4): ("C2", "D"),
        (500, 1e-2): ("C1", "^"),
        (500, 1e-3): ("C4", "v"),
        (4000, 1e-2): ("C5", "*"),
    }
    shift = {1e-2: -0.006, 1e-3: -0.002, 3.2e-4: 0.002, 1e-4: 0.006}
    for (n, rate), (col, mk) in styles.items():
        pts = [a for a in agg if a["n"] == n and a["rate"] == rate]
        if not pts:
            continue
        lab = f"DEM N={n}, $\\hat\\gamma$={rate:.0e}"
        dx = shift[rate] + {500: 0.003, 2000: 0.0, 4000: -0.003}[n]
        for a in pts:
            face = col if a["homogeneous_steady"] else "none"
            if a["flow"].startswith("NOT STEADY"):
                continue  # not a measurement of the steady state: listed in the table only
            x = a["phi"] + dx
            axs[0].errorbar(
                x, a["phi"] * a["p_bagnold"], a["phi"] * a["p_bagnold_err"], fmt=mk, color=col, mfc=face, label=lab
            )
            axs[1].errorbar(x, a["tau_over_p"], a["tau_over_p_err"], fmt=mk, color=col, mfc=face)
            axs[2].errorbar(x, a["p_over_grad"], a["p_over_grad_err"], fmt=mk, color=col, mfc=face)
            lab = None
    axs[0].set_ylabel(r"$\phi\, p/(\rho_s d^2\dot\gamma^2)$")
    axs[0].set_yscale("log")
    axs[0].legend(fontsize=7, loc="upper left")
    axs[1].set_ylabel(r"$\tau/p$")
    axs[2].set_ylabel(r"DEM $p$ / Enskog-Grad $p$")
    for ax in axs:
        ax.set_xlabel(r"$\phi$")
        ax.set_xlim(0.0, 0.56)
    axs[0].set_title("Bagnold pressure (open: no decorrelated steady state; runs still heating omitted)", fontsize=9)
    axs[1].set_title(r"stress ratio, $\mu = 0$, $e = 0.7$", fontsize=9)
    axs[2].set_title("DEM over theory", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _meta(rows: list[dict[str, Any]]) -> dict[str, Any]:
    import subprocess

    import jamrheo

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT
        ).stdout.strip()
    except OSError:
        commit = "?"
    try:
        import os

        load = tuple(round(x, 2) for x in os.getloadavg())
    except OSError:
        load = None
    engine = jamrheo.engine_version() if callable(jamrheo.engine_version) else str(jamrheo.engine_version)
    return {
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}, load {load} (shared machine)",
        "package_version": getattr(jamrheo, "__version__", "?"),
        "engine_version": engine,
        "commit": commit,
        "points": sum(1 for r in rows if r["status"] == "done"),
        "points_in_comparison": sum(1 for r in rows if r["status"] == "done" and r["in_plan"]),
        "not_done": [
            f"n={r['n']} phi={r['phi']} rate={r['rate']} seed={r['seed']}: {r['status']}"
            for r in rows
            if r["status"] != "done" and r["in_plan"]
        ],
        "cpu_s_total": float(sum(r["cpu_s"] or 0.0 for r in rows if r["status"] == "done")),
    }


def cmd_report(args: argparse.Namespace) -> None:
    from jamrheo.analysis import kinetic as kt

    csv_path = RESULTS / "hard_sphere_limit.csv"
    if args.from_csv:
        rows = rows_from_csv(csv_path)
    else:
        rows = rows_from_catalog(Path(args.catalog))
        write_csv(rows, csv_path)
    agg = aggregate(rows)
    meta = _meta(rows)
    d = kt.dilute_grad_shear(E)
    text = table_text(agg, meta)
    text += (
        f"\ndilute limit (phi -> 0), e = 0.7: Grad phi p_b = {d['phi_p_bagnold']:.5f}, tau/p = {d['tau_over_p']:.4f}; "
        f"NS phi p_b = {float(kt.ns_shear(1e-9, E)['p_bagnold']) * 1e-9:.5f}, "
        f"tau/p = {float(kt.ns_shear(1e-9, E)['tau_over_p']):.4f}\n"
    )
    extra = [r for r in rows if r["status"] == "done" and not r["in_plan"]]
    if extra:
        text += (
            "left out (superseded runs, not in the plan): "
            + "; ".join(
                f"n={r['n']} phi={r['phi']} rate={r['rate']} seed={r['seed']} cap {r['max_strain']:g}: "
                f"p_b(run) = {r['p'] / r['rate'] ** 2:.3f}, second half {r['p_win'] / r['rate'] ** 2:.3f}"
                for r in extra
            )
            + "\n"
        )
    if meta["not_done"]:
        text += "not done (left out): " + "; ".join(meta["not_done"]) + "\n"
    (RESULTS / "hard_sphere_limit.txt").write_text(text)
    (RESULTS / "hard_sphere_limit.json").write_text(
        json.dumps({"meta": {**meta, "cuts": CUTS, "e": E, "mu": 0.0}, "dilute_grad": d, "points": agg}, indent=1)
        + "\n"
    )
    figure(agg, FIGURE)
    print(text)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("run", help="run the DEM points into the catalog")
    a.add_argument("--catalog", default=str(DEFAULT_CATALOG))
    b = sub.add_parser("report", help="compare with kinetic theory; write CSV, txt, json, png")
    b.add_argument("--catalog", default=str(DEFAULT_CATALOG))
    b.add_argument("--from-csv", action="store_true", help="read bench/results/hard_sphere_limit.csv instead")
    args = ap.parse_args()
    if args.cmd == "run":
        cmd_run(args)
    else:
        cmd_report(args)
