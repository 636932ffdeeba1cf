"""Run checkpoints: everything a :func:`jamrheo.shear` run needs to continue bit for bit.

An engine checkpoint (``Simulation.save_checkpoint``) restores the particles,
the contact histories and the sampled series.  A run needs more to take the
same decisions after a restart: where its chunk schedule stands, the
chunk-end snapshots the banding check pools, its run control and the wall
and CPU time already spent.  A run checkpoint holds both in one file, so a
kill can never leave the two halves out of step:

====================  ====================================================
bytes                 content
====================  ====================================================
12                    magic ``b"JAMRHEO-RUN\\n"``
4 (u32 LE)            format version (:data:`FORMAT_VERSION`)
8 (u64 LE) + n        header: UTF-8 JSON (driver state, config, control)
8 (u64 LE) + n        engine checkpoint bytes
8 (u64 LE) + n        arrays: float64 LE, laid out as the header says
32                    SHA-256 of everything before it
====================  ====================================================

Nothing here executes code on load (no pickle).  Files are written
atomically (temporary file, fsync, rename, fsync of the folder), so a reader
sees the old checkpoint or the new one, never a torn one.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from ._core import CheckpointError

__all__ = ["MAGIC", "FORMAT_VERSION", "RunState", "save", "load", "atomic_write"]

MAGIC = b"JAMRHEO-RUN\n"
FORMAT_VERSION = 1
_DIGEST = 32


@dataclass
class RunState:
    """Where a shear run stands at the end of its last completed chunk."""

    #: ShearConfig.to_dict() of the run.
    config: dict[str, Any]
    #: RunControl.to_dict() of the run.
    control: dict[str, Any]
    #: Engine step at which the run started (its step 0).
    step0: int
    #: Steps done at the end of the last completed chunk (the schedule's position).
    steps: int
    #: Sample interval in steps.
    interval: int
    #: Wall and CPU seconds spent so far, over every session of the run.
    wall_s: float
    cpu_s: float
    #: How many times the run was resumed.
    resumed: int = 0
    #: Chunk-end snapshots (step, z positions, x velocities), oldest first.
    snapshots: list[tuple[int, np.ndarray, np.ndarray]] = field(default_factory=list)


def atomic_write(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` so that a kill at any moment leaves the old file or the new one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        # A raw descriptor closed in ``finally``: an interrupt (Ctrl-C, a signal handler that
        # raises) landing between ``open`` and ``with`` would leave a file object to the garbage
        # collector; here the only gap is the one instruction before ``try``.
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    dirfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dirfd)
    finally:
        os.close(dirfd)


def _u64(n: int) -> bytes:
    return struct.pack("<Q", n)


def encode(state: RunState, sim: _core.Simulation) -> bytes:
    """The checkpoint file's bytes for ``state`` and the engine state of ``sim``."""
    arrays: list[np.ndarray] = []
    snaps = []
    for step, z, vx in state.snapshots:
        snaps.append({"step": int(step), "len": int(z.size)})
        arrays += [np.ascontiguousarray(z, dtype="<f8"), np.ascontiguousarray(vx, dtype="<f8")]
    header = {
        "config": state.config,
        "control": state.control,
        "step0": state.step0,
        "steps": state.steps,
        "interval": state.interval,
        "wall_s": state.wall_s,
        "cpu_s": state.cpu_s,
        "resumed": state.resumed,
        "snapshots": snaps,
        "engine_version": _core.engine_version(),
    }
    head = json.dumps(header, allow_nan=False).encode()
    engine = sim.checkpoint_bytes()
    blob = b"".join(a.tobytes() for a in arrays)
    body = b"".join(
        [
            MAGIC,
            struct.pack("<I", FORMAT_VERSION),
            _u64(len(head)),
            head,
            _u64(len(engine)),
            engine,
            _u64(len(blob)),
            blob,
        ]
    )
    return body + hashlib.sha256(body).digest()


def save(path: str | os.PathLike[str], state: RunState, sim: _core.Simulation) -> None:
    """Write a run checkpoint atomically."""
    atomic_write(path, encode(state, sim))


def decode(data: bytes, source: str = "run checkpoint") -> tuple[RunState, _core.Simulation]:
    """Inverse of :func:`encode`; refuses anything damaged, foreign or of another version."""

    def bad(why: str) -> CheckpointError:
        return CheckpointError(f"{source}: {why}")

    if len(data) < len(MAGIC) + 4 + 3 * 8 + _DIGEST or not data.startswith(MAGIC):
        raise bad("not a jamrheo run checkpoint (bad magic or too short)")
    body, digest = data[:-_DIGEST], data[-_DIGEST:]
    (version,) = struct.unpack_from("<I", body, len(MAGIC))
    if version != FORMAT_VERSION:
        raise bad(f"format version {version}, this jamrheo reads version {FORMAT_VERSION}")
    if hashlib.sha256(body).digest() != digest:
        raise bad("checksum mismatch (truncated or corrupted)")
    pos = len(MAGIC) + 4
    parts = []
    for _ in range(3):
        if pos + 8 > len(body):
            raise bad("truncated")
        (n,) = struct.unpack_from("<Q", body, pos)
        pos += 8
        if pos + n > len(body):
            raise bad("truncated")
        parts.append(body[pos : pos + n])
        pos += n
    if pos != len(body):
        raise bad("trailing bytes")
    head_b, engine, blob = parts
    try:
        head = json.loads(head_b.decode())
        snaps = []
        off = 0
        flat = np.frombuffer(blob, dtype="<f8")
        for s in head["snapshots"]:
            n = int(s["len"])
            z, vx = flat[off : off + n].copy(), flat[off + n : off + 2 * n].copy()
            off += 2 * n
            snaps.append((int(s["step"]), z, vx))
        if off != flat.size:
            raise ValueError("array section does not match the header")
        state = RunState(
            config=dict(head["config"]),
            control=dict(head["control"]),
            step0=int(head["step0"]),
            steps=int(head["steps"]),
            interval=int(head["interval"]),
            wall_s=float(head["wall_s"]),
            cpu_s=float(head["cpu_s"]),
            resumed=int(head["resumed"]),
            snapshots=snaps,
        )
    except (ValueError, KeyError, TypeError) as err:
        raise bad(f"malformed header: {err}") from None
    sim = _core.Simulation.from_checkpoint_bytes(engine)
    return state, sim


def load(path: str | os.PathLike[str]) -> tuple[RunState, _core.Simulation]:
    """Read a run checkpoint written by :func:`save`."""
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise CheckpointError(f"cannot read run checkpoint {path}: {err.strerror or err}") from None
    return decode(data, source=str(path))
