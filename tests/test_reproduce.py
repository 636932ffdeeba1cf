"""`python -m jamrheo.reproduce --quick`: the reproduction end to end on a small grid (sweep, fit,
phi_c, figures) in about half a minute, and the campaign's stage plan."""

from __future__ import annotations

from pathlib import Path

import pytest

from jamrheo import reproduce

pytest.importorskip("matplotlib")


def test_quick_reproduction_end_to_end(tmp_path: Path) -> None:
    out = reproduce.run_quick(tmp_path)
    assert out["points"] == 10
    assert len(out["figures"]) >= 6 and all(Path(f).stat().st_size > 5_000 for f in out["figures"])
    est = {e.method: e for e in out["phic"].estimates}
    # N = 250 and 3-strain runs: phi_c to within 0.01 of the paper's 0.587 by the two robust methods.
    assert abs(est["joint_fit"].value - 0.587) < 0.01
    assert abs(est["separatrix"].value - 0.587) < 0.01
    # A small grid may not pin every constant; the notes say what was and was not determined.
    assert reproduce._fit_notes(out["fit"])


def test_stage_plan_matches_the_docstring() -> None:
    st = reproduce.stages()
    assert set(st) == set("ABCDEF")
    assert len(st["A"]) == 380 and len(st["B"]) == 152 and len(st["E"]) == 45
    # phi spacing 0.005 within 0.02 of phi_c(mu) (Table I), coarser outside.
    grid = reproduce.phi_grid(0.587)
    near = [p for p in grid if abs(p - 0.587) <= 0.02 + 1e-9]
    assert len(near) == 9 and max(b - a for a, b in zip(near, near[1:], strict=False)) <= 0.005 + 1e-9
    assert min(grid) == 0.45 and max(grid) == pytest.approx(0.637)
    keys = [p.key for s in st.values() for p in s]
    assert len(keys) == len(set(keys)), "a point planned twice"


def test_main_refuses_an_unknown_stage(capsys: pytest.CaptureFixture[str]) -> None:
    assert reproduce.main(["--full", "--stage", "AZ", "--root", "/nonexistent"]) == 2
    assert "stage" in capsys.readouterr().err
