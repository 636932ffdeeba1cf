#!/usr/bin/env python3
"""Chart cost against error from the CSV part of `accuracy_cost` output.

cargo run --release -p dem-core --example accuracy_cost -- --csv > bench/results/accuracy_cost.txt
python bench/plot_accuracy_cost.py bench/results/accuracy_cost.txt bench/results/accuracy_cost.png
"""

from __future__ import annotations

import io
import sys

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter


def main(src: str, dst: str) -> int:
    text = open(src).read()
    csv = text[text.index("dt_over_tc,") :]
    d = np.genfromtxt(io.StringIO(csv), delimiter=",", names=True)
    cost = d["cpu_s_per_strain"]
    fig = Figure(figsize=(6.4, 4.4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    bias50 = np.abs(d["p50"] / d["p50"][-1] - 1)
    bias62 = np.abs(d["p62"] / d["p62"][-1] - 1)
    se50 = np.hypot(d["p50_se"] / d["p50"], d["p50_se"][-1] / d["p50"][-1])
    se62 = np.hypot(d["p62_se"] / d["p62"], d["p62_se"][-1] / d["p62"][-1])
    ax.loglog(cost, d["restitution_rel_err"], "o-", label="restitution e (closed form)")
    ax.loglog(cost, d["energy_rel_err"], "s-", label="energy, elastic gas (exact)")
    ax.errorbar(cost[:-1], bias50[:-1], yerr=se50[:-1], fmt="^", capsize=2, label=r"$p$ at $\phi=0.50$ vs $t_c/200$")
    ax.errorbar(cost[:-1], bias62[:-1], yerr=se62[:-1], fmt="v", capsize=2, label=r"$p$ at $\phi=0.62$ vs $t_c/200$")
    for c, f in zip(cost, d["dt_over_tc"]):
        ax.annotate(
            f"1/{1 / f:.0f}",
            (c, d["restitution_rel_err"][list(cost).index(c)]),
            textcoords="offset points",
            xytext=(4, 4),
            fontsize=7,
        )
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("CPU seconds per unit strain, standard scene (N = 2000, 1 thread)")
    ax.set_ylabel("relative error")
    ax.set_title(r"Cost against error as $\Delta t/t_c$ grows")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(dst, dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
