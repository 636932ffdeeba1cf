"""Particle snapshots as extended-XYZ frames, which OVITO and ASE open.

One file per frame (``frame_000003.xyz`` is the third multiple of the
snapshot strain), so a resumed run that writes a frame again writes the same
file.  Each frame holds positions, radii, velocities and spins (angular
velocities), and the sheared box as a lattice: the Lees-Edwards image above
is displaced by the offset along x, which is the periodic cell with third
vector ``(offset, 0, L_z)``.  Flow is along x, the gradient along z.

Columns are named as OVITO maps them: ``pos``, ``radius``, ``velo``
(Velocity) and ``omega`` (Angular Velocity; OVITO reads a ``spin`` column
as its magnetic Spin).  ASE keeps ``radius``, ``velo`` and ``omega`` as
``atoms.arrays`` entries.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ._core import Simulation
from .runstate import atomic_write

__all__ = ["frame_path", "write_frame", "frame_text"]


def frame_path(folder: str | os.PathLike[str], index: int) -> Path:
    return Path(folder) / f"frame_{index:06d}.xyz"


def frame_text(sim: Simulation) -> str:
    """The extended-XYZ text of the current state of ``sim``."""
    lx, ly, lz = (float(v) for v in sim.box)
    off = float(sim.offset)
    lattice = f"{lx!r} 0.0 0.0 0.0 {ly!r} 0.0 {off!r} 0.0 {lz!r}"
    x, v, w = sim.positions, sim.velocities, sim.spins
    r = 0.5 * sim.diameters
    head = (
        f'Lattice="{lattice}" Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3:omega:R:3 '
        f'pbc="T T T" time={sim.time!r} strain={sim.strain!r} step={sim.step} '
        f"shear_rate={sim.shear_rate!r} le_offset={off!r}"
    )
    cols = np.column_stack([x, r, v, w])
    body = "\n".join("X " + " ".join(repr(float(c)) for c in row) for row in cols)
    return f"{sim.n}\n{head}\n{body}\n"


def write_frame(folder: str | os.PathLike[str], index: int, sim: Simulation) -> Path:
    """Write frame ``index`` of ``sim`` into ``folder`` (atomically); returns its path."""
    path = frame_path(folder, index)
    atomic_write(path, frame_text(sim).encode())
    return path
