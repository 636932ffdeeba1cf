"""Rerun a reproduction-campaign point with another seed: what the seed checks of bench/ share.

The campaign has one seed a point; ``refit_seed_check.py`` and ``qs_minimum_seeds.py`` rerun
chosen points (the main scene: N = 2000, Hooke, e = 0.7) with the same configuration and run
control and another seed, to tell a model's miss or a physical effect from seed scatter.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RECORDS = ROOT / "bench/results/reproduction/points"


def campaign_record(mu: float, phi: float, rate: float) -> dict:
    """The campaign's record of the main-scene point (mu, phi, rate)."""
    from jamrheo.sweep.records import iter_records

    for rec in iter_records(RECORDS):
        c = rec["config"]
        if (c["mu"], c["phi"], c["rate"], c["n"], c["contact"], c["e"]) == (mu, phi, rate, 2000, "hooke", 0.7):
            return rec
    raise SystemExit(f"no campaign record at mu={mu} phi={phi} rate={rate}")


def rerun(job: tuple[dict, int]) -> dict:
    """Run ``record`` again with ``seed`` (job = (record, seed)); a picklable pool task."""
    import jamrheo
    from jamrheo.sweep.points import Point

    rec, seed = job
    pt = Point.from_spec(rec)
    r = jamrheo.shear(pt.config.replace(seed=seed), control=pt.control)
    return {
        "seed": seed,
        "p": r.p,
        "p_err": r.p_err,
        "tau": r.tau,
        "tau_err": r.tau_err,
        "strain": r.strain,
        "converged": r.converged,
        "cpu_s": r.cpu_s,
    }
