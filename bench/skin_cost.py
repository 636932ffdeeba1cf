"""What the Verlet skin costs: shear_bench speed at skins 0.05-0.4 d in three regimes, interleaved.

    python bench/skin_cost.py [--repeats 3]
    python bench/skin_cost.py --table bench/results/skin_speed.json   # the auto settings' table

The second form measures the engine's speed (Python API, CPU time, N = 2000, phi 0.58, mu 0.5)
over skins and over the strain a step takes (rate x dt/t_c from 2e-6 to 1e-2): the faster a flow
moves per step, the sooner a thin skin is used up and the more a rebuild costs per step, so the
best skin grows with it. bench/auto_tables.py puts the table into the auto settings, which pick
the fastest skin and count its speed in a candidate's cost.

The skin changes which open pairs the list holds and how often it is rebuilt, never which pairs
touch, so it trades cost alone (the answer moves by rounding only).  Each repeat runs every skin
once per scene, in turn, and the ratio to skin 0.1 (the default) is taken within the repeat, so
a shared machine's load cancels; the table gives the median ratio and speed over repeats.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKINS = (0.05, 0.1, 0.2, 0.4)
#: Scene -> (shear_bench flags, steps). A run starts from the streaming profile without
#: fluctuations, so at 1e-3 it runs 2 strains (62 000 steps) to reach the flowing state; the
#: quasi-static packing is jammed from the start (20 000 steps, 0.06 strain).
SCENES = {
    "inertial (phi 0.50, mu 0.5, 1e-3)": (["--phi", "0.50", "--mu", "0.5", "--rate", "1e-3"], 62000),
    "near phi_c (phi 0.587, mu 0.5, 1e-3)": (["--phi", "0.587", "--mu", "0.5", "--rate", "1e-3"], 62000),
    "quasi-static (phi 0.62, mu 0.5, 1e-4)": (["--phi", "0.62", "--mu", "0.5", "--rate", "1e-4"], 20000),
}


def speed(args: list[str], skin: float, steps: int) -> float:
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "dem-core", "--example", "shear_bench", "--"]
    cmd += ["--n", "2000", *args, "--skin", str(skin), "--steps", str(steps), "--threads", "1"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True).stdout
    line = [ln for ln in out.splitlines() if ln.startswith("particle_steps_per_s=")][-1]
    return float(line.split("=")[1])


#: (rate, dt/t_c) of the speed table: the strain a step takes spans 2e-6 to 1e-2.
TABLE_STEPS = ((1e-4, 1 / 50), (1e-3, 1 / 50), (1e-3, 1 / 10), (1e-2, 1 / 50), (1e-2, 1 / 10), (1e-1, 1 / 10))
TABLE_SKINS = (0.1, 0.2, 0.3, 0.4)


def speed_api(rate: float, dt: float, skin: float, steps: int = 4000) -> float:
    """Particle-steps per CPU second, after one strain (at most 30 000 steps) to leave the start."""
    import time

    from jamrheo import Simulation

    sim = Simulation(n=2000, phi=0.58, mu=0.5, shear_rate=rate, dt_over_tc=dt, skin=skin, sample_interval=50, seed=1)
    sim.run(min(30000, sim.steps_for_strain(1.0)))
    t0 = time.process_time()
    sim.run(steps)
    return 2000 * steps / (time.process_time() - t0)


def table(path: str, repeats: int) -> None:
    import json

    rows = []
    for rate, dt in TABLE_STEPS:
        runs = [{s: speed_api(rate, dt, s) for s in TABLE_SKINS} for _ in range(repeats)]
        for s in TABLE_SKINS:
            speed = statistics.median(r[s] for r in runs)
            ratio = statistics.median(r[s] / r[0.1] for r in runs)
            rows.append({"rate": rate, "dt_over_tc": dt, "skin": s, "speed": speed, "vs_skin_0.1": ratio})
            print(
                f"rate {rate:g} dt/t_c 1/{1 / dt:.3g} (strain per step {rate * dt:.2g}) skin {s}: "
                f"{speed / 1e6:.2f} M p-s/s, x{ratio:.3f} of skin 0.1",
                flush=True,
            )
    Path(path).write_text(
        json.dumps({"scene": "n 2000, phi 0.58, mu 0.5, e 0.7, hooke", "rows": rows}, indent=1) + "\n"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--table", help="measure the auto settings' skin table into this JSON file instead")
    a = ap.parse_args()
    if a.table:
        table(a.table, a.repeats)
        return
    subprocess.run(
        ["cargo", "build", "--quiet", "--release", "-p", "dem-core", "--example", "shear_bench"], cwd=ROOT, check=True
    )
    print("| scene | skin / d | particle-steps/s (median) | cost vs skin 0.1 (median of repeats) |")
    print("|---|---|---|---|")
    for name, (args, steps) in SCENES.items():
        ratios: dict[float, list[float]] = {s: [] for s in SKINS}
        speeds: dict[float, list[float]] = {s: [] for s in SKINS}
        for _ in range(a.repeats):
            got = {s: speed(args, s, steps) for s in SKINS}
            for s in SKINS:
                speeds[s].append(got[s])
                ratios[s].append(got[0.1] / got[s])
        for s in SKINS:
            print(f"| {name} | {s:g} | {statistics.median(speeds[s]):.3g} | {statistics.median(ratios[s]):.3f} |")


if __name__ == "__main__":
    main()
