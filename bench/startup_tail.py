"""How much of the start-up transient the stopping rule leaves in a mean, measured on recorded runs.

Every record under ``bench/results`` keeps its whole p(t), tau(t) series, and a run's trajectory
does not depend on where it stops (a seed fixes it), so the first S strains of a long run are the
run the stopping rule would have stopped at S.  This replays the rule (``jamrheo.stats.assess``
on p and tau every 0.5 strain from the least strain on; the drift test on p only, since
the fluctuation energy is not in the records) with each (discard strain, least strain) pair, and
compares the mean it would have reported with the same run's mean over strains ``REF_FROM``-end.

    python bench/startup_tail.py replay  [--out bench/results/tradeoff/startup_tail_replay.txt]
    python bench/startup_tail.py campaign [--out bench/results/reproduction/startup_tail.txt]
    python bench/startup_tail.py stage-g [--out bench/results/reproduction/startup_tail_stage_g.txt]

``replay``: the tradeoff study's 10-strain and long runs at mu 0.5, phi 0.50, gamma_hat 1e-3
(N >= 1000, dt <= t_c/50; 28 runs), the point where runs stopped at 2.5 strains read p high.
``campaign``: the reproduction's runs of >= 6 strains, per regime, with the MSER cut alone (as
they were measured) and with a discard floor, against their own mean from strain 3.5 (and 4.5).
``stage-g``: the campaign's points measured twice, first with the MSER cut alone and a least
strain of 2, then (stage G) with the start-up floor: the old record's p and tau over the new's,
per regime (the same trajectory, so the difference is what the old window kept of the tail, plus
the noise of the strain the new run added).
"""

from __future__ import annotations

import argparse
import glob
import gzip
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from jamrheo import stats  # noqa: E402
from jamrheo.run import discard_floor  # noqa: E402

REF_FROM = 5.0
#: phi_c per mu (the campaign's separatrix values, docs/reproduction.md) for the regime split.
PHI_C = {0.0: 0.638, 0.1: 0.613, 0.3: 0.595, 0.5: 0.591, 1.0: 0.585}


def _records(folder: str):
    for f in sorted(glob.glob(str(ROOT / folder / "*.json.gz"))):
        with gzip.open(f) as fh:
            yield json.load(fh)


def _cut(st: np.ndarray, p: np.ndarray, tau: np.ndarray, upto: float, discard: float, rel: float):
    m = st <= upto + 1e-9
    floor = discard_floor(st[m], discard)
    v = stats.assess({"p": p[m], "tau": tau[m]}, rel_err_target=rel, drift_keys=("p",), min_start=floor)
    return v["p"].mean, v["p"].se, v.converged


def replay(out: Path | None) -> None:
    runs, seen = [], set()
    for d in _records("bench/results/tradeoff/points"):
        c = d["config"]
        if (c["mu"], c["phi"], c["rate"]) != (0.5, 0.5, 1e-3) or c["n"] < 1000 or c["dt_over_tc"] > 0.02:
            continue
        if d["result"]["strain"] < 9.9:
            continue
        k = (c["n"], c["dt_over_tc"], c["seed"])
        if k in seen:  # the long runs and the 10-strain runs of one seed are one trajectory
            continue
        seen.add(k)
        s = d["series"]
        runs.append((np.array(s["strain"]), np.array(s["p"]), np.array(s["tau"])))
    lines = [
        f"# replayed stopping rule, mu 0.5 phi 0.50 gamma_hat 1e-3, {len(runs)} runs (N 1000-16000, dt t_c/50-t_c/200);",
        f"# error = reported p / the same run's mean over strain {REF_FROM:g}-10 - 1 (that reference has its own",
        "# 0.4-3 % noise, which the rms includes); stated = median stated relative error of p",
        "# net = rms with the reference's own blocking error taken out in quadrature",
        "target discard least | bias p        | rms   | net   | stated | strain used (median, mean)",
    ]
    for rel in (0.1, 0.05, 0.02):
        for discard, least in ((0.0, 2.0), (0.0, 5.0), (1.0, 3.0), (1.5, 4.0), (2.0, 4.0), (2.0, 5.0), (2.5, 5.0)):
            errs, used, stated, ref_var = [], [], [], []
            for st, p, tau in runs:
                ref = p[st >= REF_FROM].mean()
                ref_var.append((stats.blocking_analysis(p[st >= REF_FROM]).se / ref) ** 2)
                upto = least
                while True:
                    mean, se, ok = _cut(st, p, tau, upto, discard, rel)
                    if ok or upto >= 9.99:
                        break
                    upto += 0.5
                errs.append(mean / ref - 1)
                used.append(upto)
                stated.append(se / mean)
            e = np.array(errs)
            net = np.sqrt(max((e**2).mean() - np.mean(ref_var), 0.0))
            lines.append(
                f"{rel:6.2f} {discard:7.1f} {least:5.1f} | {100 * e.mean():+5.2f} ± {100 * e.std(ddof=1) / np.sqrt(e.size):.2f} % "
                f"| {100 * np.sqrt((e**2).mean()):4.2f} % | {100 * net:4.2f} % | {100 * np.median(stated):4.2f} % "
                f"| {np.median(used):4.2f}, {np.mean(used):4.2f}"
            )
    _emit(lines, out)


def campaign(out: Path | None) -> None:
    rows: dict[str, list[list[float]]] = defaultdict(list)
    floors = (0.0, 1.0, 2.0, 3.0)
    for d in _records("bench/results/reproduction/points"):
        c, r = d["config"], d["result"]
        if "series" not in d or c["contact"] != "hooke" or not r.get("homogeneous", True) or c["mu"] not in PHI_C:
            continue
        st, p = np.array(d["series"]["strain"]), np.array(d["series"]["p"])
        if st[-1] < 5.9:
            continue
        dphi = c["phi"] - PHI_C[c["mu"]]
        reg = "inertial" if dphi < -0.02 else "near phi_c" if dphi < 0.01 else "quasi-static"
        reg += " rate>=1e-3" if c["rate"] >= 1e-3 else " rate<1e-3"
        cut = r["transient_strain"]
        row = []
        for ref_from in (3.5, 4.5):
            ref = p[st >= ref_from].mean()
            row += [p[st >= max(cut, f)].mean() / ref - 1 for f in floors]
        rows[reg].append(row + [cut])
    head = " ".join(f"floor {f:g}".rjust(13) for f in floors)
    lines = [
        "# campaign runs of >= 6 strains (whole run used, as recorded): mean p from max(MSER cut, floor) on,",
        "# over the same run's mean from strain 3.5 (first block) and 4.5 (second), minus 1; mean ± se over runs",
        f"regime                   runs  MSER cut | {head} | {head}",
    ]
    for reg in sorted(rows):
        a = np.array(rows[reg])
        m, se = a[:, :-1].mean(0), a[:, :-1].std(0, ddof=1) / np.sqrt(len(a))
        cells = [f"{100 * x:+5.2f}±{100 * s:4.2f}".rjust(13) for x, s in zip(m, se)]
        k = len(floors)
        lines.append(
            f"{reg:24s} {len(a):4d} {np.median(a[:, -1]):8.2f} | {' '.join(cells[:k])} | {' '.join(cells[k:])}"
        )
    _emit(lines, out)


def stage_g(out: Path | None) -> None:
    legacy: dict[tuple, dict] = {}
    floored: dict[tuple, dict] = {}
    for d in _records("bench/results/reproduction/points"):
        c, r = d["config"], d["result"]
        ident = tuple(sorted((k, v) for k, v in c.items() if k != "threads"))
        (floored if d["control"].get("discard_strain", 0.0) > 0 else legacy)[ident] = {"c": c, "r": r}
    rows: dict[str, list[list[float]]] = defaultdict(list)
    for ident, new in floored.items():
        old = legacy.get(ident)
        if old is None or new["c"]["mu"] not in PHI_C:
            continue
        c = new["c"]
        dphi = c["phi"] - PHI_C[c["mu"]]
        reg = "inertial" if dphi < -0.02 else "near phi_c" if dphi < 0.01 else "quasi-static"
        reg += " rate>=1e-3" if c["rate"] >= 1e-3 else " rate<1e-3"
        o, n = old["r"], new["r"]
        rows[reg].append([o["p"] / n["p"] - 1, o["tau"] / n["tau"] - 1, o["strain"], n["strain"], n["cpu_s"]])
    lines = [
        "# campaign points run twice: the old record (MSER cut alone, least strain 2, stopped < 5 strains)",
        "# against its stage-G re-run (start-up floor 2, least strain 5): old / new - 1, mean ± se over points",
        "regime                   points | p old/new - 1  | tau old/new - 1 | strain old, new (median) | CPU s new",
    ]
    for reg in sorted(rows):
        a = np.array(rows[reg])
        m, se = a.mean(0), a.std(0, ddof=1) / np.sqrt(len(a)) if len(a) > 1 else np.full(a.shape[1], np.nan)
        lines.append(
            f"{reg:24s} {len(a):6d} | {100 * m[0]:+5.2f} ± {100 * se[0]:4.2f} % | {100 * m[1]:+5.2f} ± {100 * se[1]:4.2f} %  "
            f"| {np.median(a[:, 2]):4.2f}, {np.median(a[:, 3]):4.2f}               | {a[:, 4].sum():.0f}"
        )
    _emit(lines, out)


def _emit(lines: list[str], out: Path | None) -> None:
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if out is not None:
        out.write_text(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("replay", "campaign", "stage-g"))
    ap.add_argument("--out", type=Path)
    a = ap.parse_args()
    {"replay": replay, "campaign": campaign, "stage-g": stage_g}[a.what](a.out)


if __name__ == "__main__":
    main()
