"""What a sweep costs besides the simulations: the catalog, and the local pool of worker processes.

    python bench/sweep_bench.py [--points 100] [--workers 2] [--tmp DIR] > bench/results/sweep_bench.txt

(a) The catalog: the time spent in the catalog operations a sweep makes for one point (queue it,
    mark it running, record it done with its series, read the counts; and a full `sweep status`),
    against the run time of a realistic point (N = 2000, rate 1e-2, 3 strain).
(b) The local pool: a sweep of short points (n = 200, a fraction of a strain each) on 2 worker
    processes: total wall, points per minute, and where the time per point goes (the start-up of
    a worker process, measured alone, against the simulation it runs).

Timings are wall-clock on whatever else the machine is doing (the load average is printed);
catalog operations are fsync'd SQLite transactions, so they depend on the disk under --tmp.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import jamrheo
from jamrheo import sweep
from jamrheo._json import json_safe
from jamrheo.catalog import Catalog
from jamrheo.sweep.sinks import open_sink
from jamrheo.sweep.status import status


def machine() -> str:
    cpu = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
        ).stdout.strip()
    except OSError:
        commit = "?"
    return (
        f"# machine: nproc={os.cpu_count()} cpu={cpu!r} load={tuple(round(x, 2) for x in os.getloadavg())}\n"
        f"# python {platform.python_version()}, jamrheo {jamrheo.__version__}, engine {jamrheo.engine_version()}, "
        f"commit {commit}"
    )


def ms(xs: list[float]) -> str:
    return f"{1e3 * statistics.median(xs):8.2f} {1e3 * max(xs):8.2f}"


def quiet_shear(*args, **kw) -> jamrheo.ShearResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", jamrheo.JamrheoWarning)
        return jamrheo.shear(*args, **kw)


# ---------------------------------------------------------------------------- (a) the catalog


def catalog_overhead(tmp: Path, reps: int) -> float:
    """Prints part (a); returns the realistic point's CPU seconds."""
    print("\n(a) catalog operations per point, against a realistic point's run")
    point = sweep.grid(0.60, 1e-2, n=2000, seed=1, max_strain=3.0, min_strain=3.0, rel_err=0.5)[0]
    t0, c0 = time.perf_counter(), time.process_time()
    res = quiet_shear(point.config, control=point.control)
    run_wall, run_cpu = time.perf_counter() - t0, time.process_time() - c0
    # what the sweep process gets back: the worker's result.json, parsed
    record = json.loads(json.dumps(json_safe({"key": point.key, "ok": True, "result": res.to_dict()})))
    n_samples = len(record["result"]["series"]["p"])
    print(
        f"  point: N=2000 phi=0.60 rate=1e-2, strain {res.strain:.3g}, {res.steps} steps, "
        f"{n_samples} samples in its series; run {run_wall:.2f} s wall, {run_cpu:.2f} s CPU (1 thread)"
    )

    out = tmp / "runs.sqlite"
    sink = open_sink(out)  # what run_sweep opens: the catalog, WAL, synchronous = FULL
    pts = sweep.grid(0.60, 1e-2, n=2000, seed=list(range(2, 2 + reps)), max_strain=3.0, min_strain=3.0, rel_err=0.5)
    times: dict[str, list[float]] = {k: [] for k in ("add", "mark_running", "finish", "counts")}
    for p in pts:
        t = time.perf_counter()
        sink.add([p])  # a sweep adds all its points in one transaction; one at a time is the worst case
        times["add"].append(time.perf_counter() - t)
        t = time.perf_counter()
        sink.started(p)
        times["mark_running"].append(time.perf_counter() - t)
        t = time.perf_counter()
        sink.finished(p, {**record, "key": p.key})  # finish(), with the series
        times["finish"].append(time.perf_counter() - t)
        t = time.perf_counter()
        sink.cat.counts()
        times["counts"].append(time.perf_counter() - t)
    sink.close()
    batch = sweep.grid(0.60, 1e-2, n=2000, seed=list(range(1000, 1100)), max_strain=3.0, min_strain=3.0, rel_err=0.5)
    with Catalog(out) as cat:
        t = time.perf_counter()
        cat.add(batch)
        add_batch = (time.perf_counter() - t) / len(batch)
    st = []
    for _ in range(5):
        t = time.perf_counter()
        status(out)
        st.append(time.perf_counter() - t)
    print(f"  catalog on {tmp} ({reps} points, each op timed {reps} times): median and max, ms")
    print(f"    {'operation':38s}   median      max")
    for name, label in (
        ("add", "add (queue one point, own transaction)"),
        ("mark_running", "mark_running"),
        ("finish", f"finish (result and {n_samples}-sample series)"),
        ("counts", "counts (status counts)"),
    ):
        print(f"    {label:38s} {ms(times[name])}")
    print(f"    {'add, per point of a 100-point batch':38s} {1e3 * add_batch:8.2f}")
    print(f"    {'sweep status (whole summary, 1 call)':38s} {ms(st)}   ({reps + len(batch)} points in the catalog)")
    per_point = sum(statistics.median(v) for v in times.values())
    worst = sum(max(v) for v in times.values())
    print(
        f"  per point (add + mark_running + finish + counts): {1e3 * per_point:.1f} ms median, "
        f"{1e3 * worst:.1f} ms if every op took its worst time"
    )
    print(
        f"  = {100 * per_point / run_wall:.3f} % of the point's {run_wall:.2f} s run "
        f"({100 * worst / run_wall:.3f} % worst); a one-off `sweep status` is {100 * max(st) / run_wall:.3f} %"
    )
    verdict = "under" if worst / run_wall < 0.01 else "NOT under"
    print(f"  -> the catalog's overhead is {verdict} 1 % of a point (worst case); a point at the paper's")
    print("     20-strain cap or lower rate runs longer still, so the fraction only shrinks.")
    return run_cpu


# ---------------------------------------------------------------------------- (b) the local pool


def child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def self_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def startup(tmp: Path, reps: int) -> dict[str, tuple[float, float]]:
    """Median (wall, CPU) seconds of a fresh interpreter doing only this, in a subprocess."""
    done = tmp / "done-point"
    done.mkdir()
    (done / "result.json").write_text(json.dumps({"key": "x", "ok": True, "result": {}}))
    cases = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
        "python -c 'import scipy.stats, scipy.spatial'": [sys.executable, "-c", "import scipy.stats, scipy.spatial"],
        "python -c 'import jamrheo'": [sys.executable, "-c", "import jamrheo"],
        "python -m jamrheo.sweep.worker (a done point)": [sys.executable, "-m", "jamrheo.sweep.worker", str(done)],
    }
    out = {}
    for name, cmd in cases.items():
        walls, cpus = [], []
        for _ in range(reps):
            t, c = time.perf_counter(), child_cpu()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            walls.append(time.perf_counter() - t)
            cpus.append(child_cpu() - c)
        out[name] = (statistics.median(walls), statistics.median(cpus))
    return out


def import_profile() -> list[tuple[str, float]]:
    """Cumulative import time (s) at first import, from -X importtime, of what a worker imports."""
    err = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import jamrheo.sweep.worker"], capture_output=True, text=True
    ).stderr
    cum: dict[str, float] = {}
    for line in err.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        parts = [x.strip() for x in line.split(":", 1)[1].split("|")]
        if parts[0].isdigit():
            cum.setdefault(parts[2], int(parts[1]) * 1e-6)
    want = {
        "jamrheo": "jamrheo (all of it)",
        "jamrheo.run": "  jamrheo.run",
        "jamrheo.stats": "    jamrheo.stats (scipy.stats)",
        "jamrheo.homogeneity": "    jamrheo.homogeneity (scipy.spatial, scipy.special)",
        "jamrheo.catalog": "  jamrheo.catalog",
        "numpy": "  numpy",
        "jamrheo._core": "  jamrheo._core (the engine)",
    }
    return [(label, cum[m]) for m, label in want.items() if m in cum]


def pool(tmp: Path, n_points: int, workers: int, big_cpu: float) -> None:
    print(f"\n(b) a {n_points}-point sweep of short points on {workers} local worker processes")
    phis = [0.50, 0.52, 0.54, 0.56, 0.58]
    seeds = list(range(1, 1 + -(-n_points // len(phis))))
    run = {"max_strain": 0.3, "min_strain": 0.3, "rel_err": 0.5}
    pts = sweep.grid(phis, 1e-2, n=200, seed=seeds, **run)[:n_points]
    print(f"  points: n=200, rate 1e-2, phi {phis[0]}..{phis[-1]}, seeds 1..{seeds[-1]}, 0.3 strain each")

    # the runs alone, one after the other in this process (no pool, no catalog, no start-up)
    walls, cpus, sims = [], [], []
    for p in pts:
        t, c = time.perf_counter(), time.process_time()
        r = quiet_shear(p.config, control=p.control)
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        sims.append(r.wall_s)
    run_wall, run_cpu = statistics.mean(walls), statistics.mean(cpus)
    print(
        f"  the same runs in-process, serially: {sum(walls):.1f} s in all; per point in shear() "
        f"{1e3 * run_wall:.0f} ms wall ({1e3 * statistics.mean(sims):.0f} ms stepping {r.steps} steps, the rest "
        f"the final measurement), {1e3 * run_cpu:.0f} ms CPU"
    )

    load0 = os.getloadavg()[0]
    t, cc, sc = time.perf_counter(), child_cpu(), self_cpu()
    rows = sweep.run_sweep(pts, tmp / "pool.sqlite", workers=workers)
    wall, workers_cpu, sweep_cpu = time.perf_counter() - t, child_cpu() - cc, self_cpu() - sc
    load1 = os.getloadavg()[0]
    assert len(rows) == n_points and all(r["status"] == "done" for r in rows), "a point failed"
    slot = workers * wall / n_points  # wall seconds of one worker slot per point
    print(
        f"  run_sweep(..., workers={workers}) into a catalog: {wall:.1f} s wall, "
        f"{60 * n_points / wall:.0f} points per minute (load average {load0:.1f} before, {load1:.1f} after)"
    )
    print(
        f"  per point: {1e3 * slot:.0f} ms of a worker slot ({workers} x wall / points), "
        f"{1e3 * workers_cpu / n_points:.0f} ms CPU in its worker process, "
        f"{1e3 * sweep_cpu / n_points:.0f} ms CPU in the sweep process (catalog, files, polling, launching)"
    )
    st = startup(tmp, 5)
    print("  a fresh process, measured alone (median of 5):          wall      CPU")
    for name, (w, c) in st.items():
        print(f"    {name:50s} {1e3 * w:6.0f} ms {1e3 * c:6.0f} ms")
    sw, sc_ = st["python -m jamrheo.sweep.worker (a done point)"]
    per_cpu = workers_cpu / n_points
    print(
        f"  -> CPU per point in the worker: {1e3 * per_cpu:.0f} ms = start-up {1e3 * sc_:.0f} ms "
        f"({100 * sc_ / per_cpu:.0f} %) + the run ~{1e3 * run_cpu:.0f} ms ({100 * run_cpu / per_cpu:.0f} %) "
        f"+ the rest {1e3 * (per_cpu - sc_ - run_cpu):.0f} ms (point files, final checkpoint, result.json)"
    )
    print(
        f"  -> wall per point in a slot: {1e3 * slot:.0f} ms against {1e3 * (sw + run_wall):.0f} ms for a "
        "start-up and a run measured one at a time: the rest is waiting for a core, with the other jobs on "
        "this 2-core machine (and the sweep process), and the pool's 50 ms poll"
    )
    ideal = 60 * workers / per_cpu
    print(
        f"  -> with {workers} cores to itself the pool would be CPU-bound at about {ideal:.0f} points per minute "
        f"({workers} x 60 s / {1e3 * per_cpu:.0f} ms); measured here: {60 * n_points / wall:.0f}"
    )
    print("  what a worker spends importing (cumulative at first import, -X importtime):")
    for mod, sec in import_profile():
        print(f"    {mod:56s} {1e3 * sec:6.0f} ms")
    print(
        "  What dominates: for points this short, the process start-up, almost all of it importing scipy "
        "(scipy.stats via jamrheo.stats, scipy.spatial via jamrheo.homogeneity); not the catalog (a few ms), "
        "not the simulation."
    )
    print(
        f"  The start-up ({1e3 * sc_:.0f} ms CPU) is paid once per point: {100 * sc_ / big_cpu:.0f} % of the "
        f"N = 2000, 3-strain point of (a) ({big_cpu:.1f} s CPU), about {100 * sc_ / (big_cpu * 20 / 3):.1f} % at "
        f"the 20-strain cap, {100 * sc_ / (big_cpu * 200 / 3):.2f} % at rate 1e-3 (10x the steps per strain); "
        f"under 1 % for any point of more than {sc_ / 0.01:.0f} s of CPU."
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--reps", type=int, default=30, help="catalog operations timed per kind")
    ap.add_argument("--tmp", default=None, help="folder for the catalogs (default: the system's temp)")
    args = ap.parse_args()
    print(" ".join(["# python bench/sweep_bench.py", *sys.argv[1:]]))
    print(machine())
    print("# the machine is shared: other jobs (builds, a reproduction sweep) run at the same time")
    tmp = Path(tempfile.mkdtemp(prefix="sweep-bench-", dir=args.tmp))
    try:
        big_cpu = catalog_overhead(tmp, args.reps)
        pool(tmp, args.points, args.workers, big_cpu)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\n{machine().splitlines()[0].replace('# machine', '# at the end')}")


if __name__ == "__main__":
    main()
