"""Do auto settings meet their target, and what do they cost?  Checked at state points the tables
were not built from.

    python bench/auto_validation.py run [--workers 2]     # resumable: every finished run is kept
    python bench/auto_validation.py report [--lammps]     # the table (docs/tradeoff.md)
    python bench/auto_validation.py chart [--out PNG]     # error against CPU time, LAMMPS beside
    python bench/auto_validation.py retime --label L      # the auto and paper's runs timed again here
    python bench/auto_validation.py report --lammps --retimed L   # time to 2 % from those, raced here

At each point (off the campaign's phi grid, at rates the tradeoff study did not use):
* a conservative reference: N = 4000, dt = t_c/100, stopping at 1 %, strain 5-40, 4 seeds;
* auto runs (``settings="auto"``) at targets of 2 % and 5 %, 4 seeds each (seeds apart from
  the reference's);
* the paper's fixed settings: N = 2000, dt = t_c/50, a fixed 20-strain run, 2 seeds.
A run's error is |x / x_ref - 1| for p and tau; the report gives the RMS over seeds against the
target (with the reference's own uncertainty), and CPU seconds against the paper's.
``--lammps`` adds the time to a 2 % answer against LAMMPS running the paper's run: jamrheo's CPU
time for the paper's 20-strain run over its auto run's (both measured here), times jamrheo's speed
over LAMMPS's on the paper's settings, measured side by side at the point by compare_lammps.py's
speed mode (best settings; races kept in bench/results/auto_validation_lammps.txt and reused).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "results" / "auto_validation.json"
RACES = ROOT / "bench" / "results" / "auto_validation_lammps.txt"
POINTS = {
    "mu0.3 phi0.525 1e-2": {"phi": 0.525, "mu": 0.3, "rate": 1e-2},
    "mu1 phi0.545 1e-2": {"phi": 0.545, "mu": 1.0, "rate": 1e-2},
    "mu0 phi0.60 1e-2": {"phi": 0.60, "mu": 0.0, "rate": 1e-2},
    "mu0.5 phi0.59 1e-2": {"phi": 0.59, "mu": 0.5, "rate": 1e-2},
    "mu0.1 phi0.565 3.2e-3": {"phi": 0.565, "mu": 0.1, "rate": 3.2e-3},
    "mu0.3 phi0.60 1e-2": {"phi": 0.60, "mu": 0.3, "rate": 1e-2},
    "mu1 phi0.585 1e-2": {"phi": 0.585, "mu": 1.0, "rate": 1e-2},
    "mu0.3 phi0.63 1e-3": {"phi": 0.63, "mu": 0.3, "rate": 1e-3},
}
#: Points whose state the tables were later built on (v3 added a near-phi_c time-step study
#: at this state): in-sample for v3, kept because v1 and v2 ran there out of sample.
IN_SAMPLE = {"mu0.5 phi0.59 1e-2": ("auto3", "auto4", "auto5", "auto6")}
REFERENCE = {"n": 4000, "dt_over_tc": 1 / 100, "rel_err": 0.01, "min_strain": 5.0, "max_strain": 40.0}
REF_SEEDS = (1, 2, 3, 4)
AUTO_TARGETS = (0.02, 0.05)
#: Auto runs by plan version: v1 had no strain floor and the honesty factor near phi_c only
#: (its results are kept: they are why v2 exists); v2 runs 8 seeds, the first four v1's; v3
#: takes the time-step bias from the measured point nearest in rate (near phi_c: 1e-2 added); v4
#: chooses the skin from the speed table and has a quasi-static time-step table (phi 0.64, 1e-3); v5
#: runs under the stopping rule with the start-up floor (discard 2 strains, least strain 5); v6
#: ran on the tables rebuilt from the grown studies (finite size and time step at mu = 0, finite
#: size near phi_c at 1e-2, the campaign's 798 records, pooled honesty 1.28; kept as
#: bench/results/auto_tables_v6_not_adopted.json) and was not adopted: near phi_c it chose N = 500
#: at 5 %, whose short runs scatter 2.1-2.6x their stated error (docs/tradeoff.md).
#: v7 is v6 with the honesty trend (jamrheo.analysis.honesty: the factor grows as a run's particle-
#: strains shrink), fitted to the groups of v2-v6; each point runs with tables whose trend was
#: fitted without that point's groups (bench/results/auto_tables_v7/, bench/auto_tables.py).
#: The references (1 %, 5-40 strains) and the paper's runs are kept from before the floor.
AUTO_LABELS = (
    {"auto": "auto v1"}
    | {f"auto{v}": f"auto v{v}" for v in range(2, 6)}
    | {"auto6": "auto v6 (not adopted)", "auto7": "auto v7"}
)
AUTO_SEEDS = {"auto": (11, 12, 13, 14)} | {f"auto{v}": tuple(range(11, 19)) for v in range(2, 8)}
#: Versions run with tables other than the package's: the file each point's runs load.
TABLES_OF = {"auto7": lambda point: ROOT / "bench" / "results" / "auto_tables_v7" / f"{_file_name(point)}.json"}
#: The version of the package's tables (its runs are what `run` makes and `--lammps` compares; v7's
#: runs load the left-one-point-out files of TABLES_OF, the package holds the all-points fit).
CURRENT = "auto7"
PAPER = {"n": 2000, "dt_over_tc": 1 / 50, "rel_err": 0.5, "min_strain": 20.0, "max_strain": 20.0}
PAPER_SEEDS = (21, 22)
#: The paper's runs measured beside each version from v5 on (its cost ratios are taken against
#: these: CPU seconds move with the VM and its load); older versions against the first ones.
BESIDE = {"auto5": "paper5", "auto6": "paper6", "auto7": "paper7"}
PAPER_NOW = BESIDE[CURRENT]
KEEP = ("p", "p_err", "tau", "tau_err", "z", "strain", "cpu_s", "converged", "n", "dt_over_tc", "rel_err")


def _file_name(point: str) -> str:
    return "".join(c if c.isalnum() or c == "." else "_" for c in point)


def jobs(version: str = CURRENT) -> list[tuple[str, str, dict]]:
    out = []
    for name, state in POINTS.items():
        for s in REF_SEEDS:
            out.append((name, f"ref seed={s}", {**state, **REFERENCE, "seed": s}))
        tables = {"tables": str(TABLES_OF[version](name))} if version in TABLES_OF else {}
        for t in AUTO_TARGETS:
            for s in AUTO_SEEDS[version]:
                kw = {**state, "rel_err": t, "seed": s, "settings": "auto"} | tables
                out.append((name, f"{version} {t:g} seed={s}", kw))
        for s in PAPER_SEEDS:
            out.append((name, f"paper seed={s}", {**state, **PAPER, "seed": s}))
            # the paper's run again beside the version's auto runs: a cost ratio needs both measured
            # on one machine under one load (the first ones ran on another VM)
            out.append((name, f"{BESIDE[version]} seed={s}", {**state, **PAPER, "seed": s}))
    return out


def one(kw: dict) -> dict:
    import warnings

    from jamrheo import auto, shear

    # the run goes through shear(settings="auto") as a user's would, with the version's tables; the
    # worker process is reused, so the package's path is put back whatever happens
    tables = kw.pop("tables", None)
    package_tables = auto.TABLES_PATH
    try:
        if tables is not None:
            auto.TABLES_PATH = Path(tables)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = shear(**kw)
    finally:
        auto.TABLES_PATH = package_tables
    s = res.summary()
    out = {k: s[k] for k in KEEP if k in s}
    if res.auto is not None:
        out["auto"] = {
            k: res.auto[k] for k in ("config", "control", "stat_target", "bias", "bias_err", "strain", "cpu_s")
        }
    return out


def load(retimed: str | None = None) -> dict:
    """The kept runs; with `retimed`, the CPU seconds of the runs that `retime --label` ran again
    are the new ones (their results are the same to the bit, checked when they ran)."""
    done = json.loads(OUT.read_text()) if OUT.exists() else {}
    if retimed is not None:
        again = json.loads(retimed_path(retimed).read_text())["runs"]
        for point, runs in again.items():
            for key, r in runs.items():
                if not r["same_bits"]:
                    raise RuntimeError(f"{point} {key}: timed again with a different result")
                done[point][key] = {**done[point][key], "cpu_s": r["cpu_s"]}
    return done


def cmd_run(args: argparse.Namespace) -> None:
    done = load()
    todo = [(p, k, kw) for p, k, kw in jobs(args.version) if k not in done.get(p, {})]
    if args.no_auto:  # the references and the paper's runs only (they do not depend on the tables)
        todo = [(p, k, kw) for p, k, kw in todo if "settings" not in kw]
    print(f"{len(todo)} runs to do", flush=True)
    with ProcessPoolExecutor(args.workers) as ex:
        futs = {ex.submit(one, kw): (p, k) for p, k, kw in todo}
        for f in as_completed(futs):
            p, k = futs[f]
            done.setdefault(p, {})[k] = f.result()
            OUT.write_text(json.dumps(done, indent=1, sort_keys=True) + "\n")
            r = done[p][k]
            print(f"{p:24s} {k:18s} p={r['p']:.4e} strain={r['strain']:.3g} cpu={r['cpu_s']:.3g}s", flush=True)


def _machine() -> dict:
    """The CPU (compare_lammps.py's reading of it) and the commit the runs were timed at."""
    sys.path.insert(0, str(ROOT / "bench"))
    from compare_lammps import machine_info  # noqa: PLC0415 -- a bench script, not a package

    m = machine_info()
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    return {"cpu": m["cpu_model"], "nproc": m["nproc"], "commit": head.strip()}


def retimed_path(label: str) -> Path:
    return ROOT / "bench" / "results" / f"auto_validation_retime_{label}.json"


def races_path(label: str | None) -> Path:
    return RACES if label is None else ROOT / "bench" / "results" / f"auto_validation_lammps_{label}.txt"


def cmd_retime(args: argparse.Namespace) -> None:
    """The current version's auto runs and the paper's runs beside them again, one at a time, with
    the inputs they were made with: their CPU seconds on this machine and this engine (the time to a
    2 % answer is then a ratio of times measured on one machine, with races made there too), and a
    check that every result is the same to the bit as the kept one (the engine's bits do not depend
    on the CPU's vector path, and engine changes since are meant to keep them)."""
    done = load()
    path = retimed_path(args.label)
    out = json.loads(path.read_text()) if path.exists() else {"machine": _machine(), "runs": {}}
    wanted = (*(f"{CURRENT} {t:g} " for t in AUTO_TARGETS), f"{PAPER_NOW} ")
    todo = [
        (p, k, kw)
        for p, k, kw in jobs(CURRENT)
        if k.startswith(wanted) and k in done.get(p, {}) and k not in out["runs"].get(p, {})
    ]
    print(f"{len(todo)} runs to time again", flush=True)
    for p, k, kw in todo:
        r = one(dict(kw))
        kept = done[p][k]
        same = all(r[o] == kept[o] for o in ("p", "tau", "z", "strain"))
        out["runs"].setdefault(p, {})[k] = {"cpu_s": r["cpu_s"], "kept_cpu_s": kept["cpu_s"], "same_bits": same}
        path.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
        print(f"{p:24s} {k:18s} cpu={r['cpu_s']:.3g}s (kept {kept['cpu_s']:.3g}s) same bits: {same}", flush=True)


def _ratio_of(out: str) -> float | None:
    for line in out.splitlines():
        if line.startswith("median ratio jamrheo/LAMMPS"):
            return float(line.split("=")[1].split()[0])
    return None


def speed_ratio(state: dict, python: str, races: Path) -> float:
    """jamrheo's speed over LAMMPS's at its best configuration, measured side by side at the point
    (compare_lammps.py's speed mode: median over interleaved repeats); a race already in the file
    ``races`` is reused (delete the file to race again)."""
    head = f"## {state}"
    if races.exists():
        for block in races.read_text().split("\n## "):
            block = block if block.startswith("## ") else "## " + block
            if block.splitlines()[0] == head and (r := _ratio_of(block)) is not None:
                return r
    cmd = [python, str(ROOT / "bench" / "compare_lammps.py"), "--phi", str(state["phi"])]
    cmd += ["--mu", str(state["mu"]), "--rate", str(state["rate"]), "--steps", "10000", "--repeats", "3"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    with races.open("a") as fh:  # the races' own lines, kept beside the report
        fh.write(f"{head}\n{out}\n")
    r = _ratio_of(out)
    if r is None:
        raise RuntimeError(f"no speed ratio in compare_lammps.py output:\n{out}")
    return r


def cmd_report(args: argparse.Namespace) -> None:

    done = load(args.retimed)
    lines = [
        "| point | settings | runs | N, dt/t_c (median) | strain (median) | CPU s (median) | rms error p | rms error tau "
        "| within target | cost vs paper |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, state in POINTS.items():
        runs = done.get(name, {})
        ref = [r for k, r in runs.items() if k.startswith("ref ")]
        if len(ref) < 2:
            continue
        refm = {o: float(np.mean([r[o] for r in ref])) for o in ("p", "tau")}
        refe = {o: float(np.std([r[o] for r in ref], ddof=1) / math.sqrt(len(ref))) / refm[o] for o in ("p", "tau")}
        paper = [r for k, r in runs.items() if k.startswith("paper ")]
        paper_cpu = float(np.median([r["cpu_s"] for r in paper])) if paper else math.nan
        beside = {v: [r for k, r in runs.items() if k.startswith(f"{pv} ")] for v, pv in BESIDE.items()}
        base_cpu = {v: float(np.median([r["cpu_s"] for r in rs])) for v, rs in beside.items() if rs}
        now_cpu = base_cpu.get(CURRENT, paper_cpu)
        groups = [("reference", ref, None, paper_cpu)] + [
            (
                f"{label} {t:g}",
                [r for k, r in runs.items() if k.startswith(f"{prefix} {t:g} ")],
                t,
                base_cpu.get(prefix, paper_cpu),
            )
            for t in AUTO_TARGETS
            for prefix, label in AUTO_LABELS.items()
        ]
        groups.append(("paper (20 strains)", paper, None, paper_cpu))
        groups += [
            (f"paper (beside auto v{v.removeprefix('auto')})", beside[v], None, base_cpu[v])
            for v in BESIDE
            if v in base_cpu
        ]
        for label, rs, target, base in groups:
            if not rs:
                continue
            if any(label.startswith(AUTO_LABELS[v] + " ") for v in IN_SAMPLE.get(name, ())):
                label += " (in sample)"
            rms = {o: math.sqrt(np.mean([(r[o] / refm[o] - 1) ** 2 for r in rs])) for o in ("p", "tau")}
            cpu = float(np.median([r["cpu_s"] for r in rs]))
            within = ""
            if target is not None:
                ok = sum(max(abs(r[o] / refm[o] - 1) for o in ("p", "tau")) <= 2 * target for r in rs)
                within = f"{ok}/{len(rs)} within 2x; rms {'<=' if max(rms.values()) <= target else '>'} target"
            n = int(np.median([r["n"] for r in rs]))
            dt = float(np.median([r["dt_over_tc"] for r in rs]))
            ratio = f"{cpu / base:.2f}x" if paper else ""
            err = f"(ref ±{100 * refe['p']:.1f} %)" if label == "reference" else f"{100 * rms['p']:.1f} %"
            err_t = f"(ref ±{100 * refe['tau']:.1f} %)" if label == "reference" else f"{100 * rms['tau']:.1f} %"
            lines.append(
                f"| {name} | {label} | {len(rs)} | {n}, 1/{1 / dt:.3g} | {np.median([r['strain'] for r in rs]):.3g} "
                f"| {cpu:.3g} | {err} | {err_t} | {within} | {ratio} |"
            )
        if args.lammps and paper:
            # LAMMPS's time for the paper's run over jamrheo's for the auto run: the CPU time of
            # jamrheo's own paper run over its auto run (measured here, so per-step costs that
            # differ with dt count), times the speed ratio of the two engines on the paper's run.
            ratio = speed_ratio(state, args.lammps_python, races_path(args.retimed))
            mine = float(np.median([r["cpu_s"] for k, r in runs.items() if k.startswith(f"{CURRENT} 0.02 ")]))
            lines.append(
                f"| {name} | LAMMPS, the paper's run | - | 2000, 1/50 | 20 | | | | jamrheo/LAMMPS speed {ratio:.2f}x "
                f"| time to a 2 % answer: jamrheo auto {ratio * now_cpu / mine:.1f}x faster |"
            )
    print("\n".join(lines))


def _rms_error(rs: list[dict], refm: dict) -> float:
    """The larger over p and tau of the rms relative error against the reference mean."""
    return max(math.sqrt(np.mean([(r[o] / refm[o] - 1) ** 2 for r in rs])) for o in ("p", "tau"))


def cmd_chart(args: argparse.Namespace) -> None:
    """Error against CPU seconds at each point: auto at 2 % and 5 %, the paper's run in jamrheo,
    and LAMMPS running the paper's run (its CPU time = jamrheo's for that run times the speed
    ratio raced at the point; its error = that of the same protocol in jamrheo, the same physics
    as cross-checked in docs/validation.md). The reference's own uncertainty is the grey band."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    done = load(args.retimed)
    names = [n for n in POINTS if len([k for k in done.get(n, {}) if k.startswith("ref ")]) >= 2]
    ncol = 4
    nrow = math.ceil(len(names) / ncol)
    fig = Figure(figsize=(3.3 * ncol, 2.9 * nrow))
    FigureCanvasAgg(fig)
    for k, name in enumerate(names):
        runs = done[name]
        ref = [r for key, r in runs.items() if key.startswith("ref ")]
        refm = {o: float(np.mean([r[o] for r in ref])) for o in ("p", "tau")}
        refe = max(float(np.std([r[o] for r in ref], ddof=1) / math.sqrt(len(ref))) / refm[o] for o in ("p", "tau"))
        ax = fig.add_subplot(nrow, ncol, k + 1)
        ax.axhspan(1e-4, refe, color="0.85", lw=0)
        ax.axhline(0.02, color="k", lw=0.6, ls=":")
        paper = [r for key, r in runs.items() if key.startswith(f"{PAPER_NOW} ")] or [
            r for key, r in runs.items() if key.startswith("paper ")
        ]
        series = [
            (f"auto {t:g}", [r for key, r in runs.items() if key.startswith(f"{CURRENT} {t:g} ")], c)
            for t, c in zip(AUTO_TARGETS, ("C0", "C9"), strict=True)
        ]
        series.append(("jamrheo, paper's run", paper, "C1"))
        for label, rs, color in series:
            if rs:
                cpu = float(np.median([r["cpu_s"] for r in rs]))
                ax.scatter([cpu], [_rms_error(rs, refm)], color=color, label=label, zorder=3)
        if paper:
            ratio = speed_ratio(POINTS[name], args.lammps_python, races_path(args.retimed))
            cpu = float(np.median([r["cpu_s"] for r in paper])) * ratio
            ax.scatter(
                [cpu], [_rms_error(paper, refm)], marker="*", s=90, color="C3", label="LAMMPS, paper's run", zorder=3
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(1e-3, 0.2)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(name, fontsize=8)
        ax.tick_params(labelsize=7)
        if k % ncol == 0:
            ax.set_ylabel("rms error of p, tau (worse)", fontsize=7)
        if k >= len(names) - ncol:
            ax.set_xlabel("CPU seconds per run", fontsize=7)
        if k == 0:
            ax.legend(fontsize=6, frameon=False)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--workers", type=int, default=1)
    r.add_argument("--no-auto", action="store_true", help="run only the references and the paper's runs")
    r.add_argument("--version", default=CURRENT, choices=sorted(BESIDE), help="the auto version to run")
    rep = sub.add_parser("report")
    rep.add_argument("--lammps", action="store_true")
    rep.add_argument(
        "--lammps-python",
        default=sys.executable,
        help="the Python whose environment has the lammps and mpich wheels (runs compare_lammps.py)",
    )
    rt = sub.add_parser("retime")
    rt.add_argument("--label", required=True, help="names this machine's files (retime JSON, LAMMPS races)")
    ch = sub.add_parser("chart")
    ch.add_argument("--out", default=str(ROOT / "docs" / "figures" / "time_to_answer.png"))
    ch.add_argument("--lammps-python", default=sys.executable, help="as for report (races are reused if kept)")
    for p in (rep, ch):
        p.add_argument(
            "--retimed",
            metavar="LABEL",
            default=None,
            help="CPU seconds of the runs timed again by `retime --label LABEL`, LAMMPS races made beside them",
        )
    args = ap.parse_args()
    {"run": cmd_run, "report": cmd_report, "chart": cmd_chart, "retime": cmd_retime}[args.cmd](args)


if __name__ == "__main__":
    main()
