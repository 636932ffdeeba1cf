"""What the Verlet skin costs: shear_bench speed at skins 0.05-0.4 d in three regimes, interleaved.

    python bench/skin_cost.py [--repeats 3]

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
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
