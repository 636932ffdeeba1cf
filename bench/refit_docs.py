#!/usr/bin/env python3
"""Rewrite the tables of docs/refit.md in place from the committed model files, so the page and the files agree.

    python bench/refit_docs.py [--check]

Tables rewritten: the blend's pressure and stress-ratio constants per mu and its misfit per regime (from
bench/results/model_fit.json), the collapse's constants per mu and its misfit per regime (from
model_fit_collapse.json; the collapse v2 columns, a record of the older form, are kept). Each table is found by
its header line, which stays; the rows after it are replaced. `--check` changes nothing and exits 1 if the page
is out of date. Prints the headline counts either way.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "refit.md"
BLEND = ROOT / "bench" / "results" / "model_fit.json"
COLLAPSE = ROOT / "bench" / "results" / "model_fit_collapse.json"
BLEND_NAMES = "phi_c,alpha_qs,alpha_int,alpha_inert,a,b,m_star,w_qs,w_inert,c_int,c_inert"
COLLAPSE_NAMES = "phi_c,a,b,m_star,alpha_qs,alpha_int,alpha_inert,g_s,lambda_s,c_s"
REGIMES = ("quasi-static", "intermediate", "inertial", "all")


def _span(text: str, header: str) -> tuple[int, int]:
    """Where the table whose header line starts with `header` begins and ends (at its blank line)."""
    i = text.index(header)
    return i, text.index("\n\n", i)


def _table(printed: str, header: str) -> list[str]:
    """The markdown table that `refit_tables.py` printed under the header starting with `header`."""
    lines = printed.splitlines()
    k = next(n for n, line in enumerate(lines) if line.startswith(header))
    out = []
    for line in lines[k:]:
        if not line.startswith("|"):
            break
        out.append(line)
    return out


def _tables_of(model: Path, names: str) -> str:
    cmd = [sys.executable, str(ROOT / "bench" / "refit_tables.py"), str(model), "--names", names]
    return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %" if x >= 1 else f"{100 * x:.1f} %"


def _misfit_row(reg: str, m: dict, bold: bool) -> list[str]:
    w, b = str(m["within_10"]), str(m["beyond_noise"])
    if bold:
        w, b = f"**{w}**", f"**{b}**"
    return [reg, str(m["n"]), _pct(m["p_max"]), _pct(m["p_rms"]), _pct(m["tau_max"]), _pct(m["tau_rms"]), w, b]


def rewrite(s: str) -> tuple[str, dict]:
    """The page with its tables rewritten, and the headline figures."""
    blend, coll = json.loads(BLEND.read_text()), json.loads(COLLAPSE.read_text())
    printed_blend, printed_coll = _tables_of(BLEND, BLEND_NAMES), _tables_of(COLLAPSE, COLLAPSE_NAMES)

    def put(text: str, header: str, rows: list[str]) -> str:
        i, j = _span(text, header)
        return text[:i] + "\n".join(rows) + text[j:]

    s = put(
        s,
        "| mu | phi_c | alpha_qs | alpha_int | alpha_inert | a | b | m_star | w_qs |",
        _table(printed_blend, "| mu | phi_c |"),
    )
    s = put(s, "| mu | eta_s | alpha_1 | I0 |", _table(printed_blend, "| mu | eta_s |"))
    rows = _table(printed_coll, "| mu | phi_c |")
    rows[0] = rows[0].replace("m_star", "m*")
    s = put(s, "| mu | phi_c | a | b | m* |", rows)

    header = "| regime | n | p max | p rms | tau max | tau rms | within 10 % | beyond noise | paper: within 10 % |"
    i, j = _span(s, header)
    lines = s[i:j].splitlines()[:2]
    for reg in REGIMES:
        paper = blend["paper_misfit"][reg]
        cells = _misfit_row(reg, blend["misfit"][reg], bold=False) + [
            str(paper["within_10"]),
            str(paper["beyond_noise"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    s = s[:i] + "\n".join(lines) + s[j:]

    header = "| regime | n | p max | p rms | tau max | tau rms | within 10 % | beyond noise | collapse v2:"
    i, j = _span(s, header)
    old = s[i:j].splitlines()
    new = old[:2]
    for line in old[2:]:
        cells = [x.strip() for x in line.strip("|").split("|")]
        reg = cells[0]
        new.append("| " + " | ".join(_misfit_row(reg, coll["misfit"][reg], bold=reg == "all") + cells[8:10]) + " |")
    s = s[:i] + "\n".join(new) + s[j:]

    heads = {
        name: {
            "within_10": d["misfit"]["all"]["within_10"],
            "beyond_noise": d["misfit"]["all"]["beyond_noise"],
            "p_rms": round(d["misfit"]["all"]["p_rms"], 3),
            "floor": round(d["fit"]["pressure"]["floor"], 4),
        }
        for name, d in (("blend", blend), ("collapse", coll))
    }
    heads["paper"] = {k: blend["paper_misfit"]["all"][k] for k in ("within_10", "beyond_noise")}
    return s, heads


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if the page is out of date")
    args = ap.parse_args()
    before = DOC.read_text()
    after, heads = rewrite(before)
    print(json.dumps(heads))
    if args.check:
        if after != before:
            print("docs/refit.md is out of date: run python bench/refit_docs.py", file=sys.stderr)
            return 1
        return 0
    DOC.write_text(after)
    return 0


if __name__ == "__main__":
    sys.exit(main())
