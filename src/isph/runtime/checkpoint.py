"""Checkpoints: the complete state of a run between two steps, so that it can be resumed bitwise.

A checkpoint is one ``.npz`` file, ``DIR/checkpoint.npz``, written to ``checkpoint.npz.tmp``,
flushed to disk and renamed over the old one: a run killed at any instant - even by SIGKILL -
leaves the previous complete checkpoint (or the new one) readable, never a torn file.

It holds everything the next steps depend on: every particle array, the time, the step count,
the speed that sets the next dt, the probe and snapshot schedules, the statistics of the
summary, how many probe rows and which snapshots were written up to that moment, and the
pressure solver's kept AMG hierarchy - as the matrix it was built from, its age and its
iteration count, so that the resumed run rebuilds the very same preconditioner (pyamg's
smoothed-aggregation set-up is deterministic) and its Krylov iterations repeat bit for bit.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..sph.particles import ParticleSet

FORMAT_VERSION = 3  # 2: the tension release's carried set (ps.released); 3: stable particle ids (ps.id)
FILE_NAME = "checkpoint.npz"

_ARRAYS = ("x", "u", "p", "rho", "m", "kind", "normal", "a_wall", "wall_id", "owner", "free_surface", "grad_p",
           "released", "id")


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used (missing, unreadable, or of another case)."""


@dataclass
class RunState:
    """The loop's own state besides the particles."""

    t: float = 0.0
    n: int = 0
    speed: float = 0.0
    speed_body: float = 0.0  # max |u| over the fluid that is not spray (time-step control)
    probe_next: float = 0.0
    snapshot_next: float = 0.0
    probe_rows: int = 0
    snapshots: list = field(default_factory=list)  # (t, relative file) of the snapshots written
    # the summary's statistics as running sums and extremes: memory does not grow with the steps
    iterations_sum: int = 0
    iterations_max: int = 0
    solves_sum: int = 0
    dt_min: float = math.inf
    dt_max: float = 0.0
    wall_seconds: float = 0.0
    n_removed: int = 0
    # how often the safety nets acted, summed over the steps (particle-steps) and the largest shift
    guarded_sum: int = 0
    released_sum: int = 0
    collided_sum: int = 0
    shift_mean_sum: float = 0.0
    shift_max: float = 0.0


def save(path: Path, case_text: str, ps: ParticleSet, state: RunState, solver_state: dict | None) -> None:
    """Write the checkpoint atomically (temporary file, fsync, rename)."""
    path = Path(path)
    meta = {
        "format": FORMAT_VERSION, "case": case_text, "n_fluid": ps.n_fluid, "n_wall": ps.n_wall,
        "t": state.t, "n": state.n, "speed": state.speed, "speed_body": state.speed_body,
        "probe_next": state.probe_next,
        "snapshot_next": state.snapshot_next, "probe_rows": state.probe_rows, "snapshots": state.snapshots,
        "wall_seconds": state.wall_seconds, "n_removed": state.n_removed,
        "iterations_sum": state.iterations_sum, "iterations_max": state.iterations_max,
        "solves_sum": state.solves_sum, "dt_min": state.dt_min, "dt_max": state.dt_max,
        "safety_nets": [state.guarded_sum, state.released_sum, state.collided_sum, state.shift_mean_sum,
                        state.shift_max],
        "solver": None if solver_state is None else {k: v for k, v in solver_state.items() if k != "matrix"},
    }
    arrays = {f"ps_{name}": getattr(ps, name) for name in _ARRAYS}
    if solver_state is not None and solver_state.get("matrix") is not None:
        A = solver_state["matrix"]
        arrays.update(amg_data=A.data, amg_indices=A.indices, amg_indptr=A.indptr,
                      amg_shape=np.asarray(A.shape, dtype=np.int64))
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def load(path: Path, case_text: str) -> tuple[ParticleSet, RunState, dict | None]:
    """Read a checkpoint written for the case whose resolved text is ``case_text``."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            arrays = {k: z[k] for k in z.files if k != "meta"}
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no checkpoint") from None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        # truncated (a full disk), empty, or damaged (a CRC error): the run cannot go on from it
        raise CheckpointError(f"{path}: the checkpoint is damaged and cannot be read ({type(exc).__name__}: {exc}); "
                              f"start the run again with `isph run CASE --out {path.parent} --overwrite`") from None
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path}: the checkpoint is damaged (no metadata)")
    if meta.get("format") != FORMAT_VERSION:
        older = isinstance(meta.get("format"), int) and meta["format"] < FORMAT_VERSION
        raise CheckpointError(f"{path}: checkpoint format {meta.get('format')}, this isph reads {FORMAT_VERSION}"
                              + ("; it was written by an older isph (before stable particle ids): run the case "
                                 "again from the start" if older else ""))
    if meta["case"] != case_text:
        raise CheckpointError(f"{path}: the checkpoint was written for a different case than {path.parent}/case.toml")
    try:
        return _unpack(meta, arrays)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: the checkpoint is damaged (missing or wrong {exc}); start the run again "
                              f"with `isph run CASE --out {path.parent} --overwrite`") from None


def _unpack(meta: dict, arrays: dict) -> tuple[ParticleSet, RunState, dict | None]:
    ps = ParticleSet(**{name: arrays[f"ps_{name}"] for name in _ARRAYS}, n_fluid=int(meta["n_fluid"]),
                     n_wall=int(meta["n_wall"]))
    state = RunState(t=meta["t"], n=meta["n"], speed=meta["speed"], speed_body=meta["speed_body"],
                     probe_next=meta["probe_next"],
                     snapshot_next=meta["snapshot_next"], probe_rows=meta["probe_rows"],
                     snapshots=[tuple(s) for s in meta["snapshots"]], iterations_sum=meta["iterations_sum"],
                     iterations_max=meta["iterations_max"], solves_sum=meta["solves_sum"], dt_min=meta["dt_min"],
                     dt_max=meta["dt_max"], wall_seconds=meta["wall_seconds"], n_removed=meta["n_removed"])
    nets = meta.get("safety_nets", [0, 0, 0, 0.0, 0.0])
    state.guarded_sum, state.released_sum, state.collided_sum = int(nets[0]), int(nets[1]), int(nets[2])
    state.shift_mean_sum, state.shift_max = float(nets[3]), float(nets[4])
    solver = meta.get("solver")
    if solver is not None and "amg_data" in arrays:
        shape = tuple(int(v) for v in arrays["amg_shape"])
        solver["matrix"] = sp.csr_matrix((arrays["amg_data"], arrays["amg_indices"], arrays["amg_indptr"]),
                                         shape=shape)
    return ps, state, solver
