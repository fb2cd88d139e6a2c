"""Benchmarks of the building blocks, on the real code paths.

Every figure is the best wall time of several repetitions after a warm-up call
(so Numba compilation is excluded). Timings are never asserted in tests.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Callable, Sequence

import numba
import numpy as np

from .accuracy import unit_square_nodes
from .neighbours import find_neighbours
from .operators import SCHEMES, Stencil, get_scheme

H_OVER_DX = 1.3


@dataclass(frozen=True)
class BenchRecord:
    """One benchmark figure."""

    what: str
    n: int
    seconds: float
    per_particle_us: float
    detail: str


def best_time(fn: Callable[[], object], repeats: int) -> float:
    """Best wall time of ``repeats`` calls of ``fn``."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_neighbours(ns: Sequence[int], repeats: int = 3, seed: int = 0) -> list[BenchRecord]:
    """Cell-linked-list search of uniformly random particles in the unit square, h = 1.3 dx, radius 2h."""
    rng = np.random.default_rng(seed)
    find_neighbours(rng.random((100, 2)), 0.1)  # compile
    out = []
    for n in ns:
        x = rng.random((n, 2))
        radius = 2.0 * H_OVER_DX / math.sqrt(n)
        nl = find_neighbours(x, radius)
        t = best_time(lambda: find_neighbours(x, radius), repeats)
        out.append(BenchRecord("neighbours", n, t, t / n * 1e6, f"{nl.nnz / n:.1f} neighbours per particle"))
    return out


def bench_gradients(ns: Sequence[int], schemes: Sequence[str] = tuple(SCHEMES), repeats: int = 5) -> list[BenchRecord]:
    """prepare() and gradient() of each scheme on scrambled-Halton nodes, h = 1.3 dx."""
    small = unit_square_nodes("random", 64)
    st = Stencil.build(small, 1 / 64, H_OVER_DX / 8)
    for name in schemes:
        get_scheme(name).prepare(st).gradient(small[:, 0])  # compile
    out = []
    for n in ns:
        x = unit_square_nodes("random", n)
        dx = 1.0 / math.sqrt(n)
        st = Stencil.build(x, dx * dx, H_OVER_DX * dx)
        f = np.sin(x[:, 0]) * np.cos(x[:, 1])
        for name in schemes:
            scheme = get_scheme(name)
            op = scheme.prepare(st)
            tp = best_time(lambda: scheme.prepare(st), repeats)
            ta = best_time(lambda: op.gradient(f), repeats)
            out.append(BenchRecord(f"gradient {name} prepare", n, tp, tp / n * 1e6, f"{op.n_fallback} fallbacks"))
            out.append(BenchRecord(f"gradient {name} apply", n, ta, ta / n * 1e6, "two CSR products"))
    return out


def environment() -> str:
    """One line describing the threads the figures were measured with."""
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(f"{i['internal_api']} {i['num_threads']} threads" for i in threadpool_info())
    except Exception:  # threadpoolctl is optional
        blas = "BLAS threads unknown"
    return f"numba {numba.__version__} with {numba.get_num_threads()} threads; {blas}"


def format_records(records: Sequence[BenchRecord]) -> str:
    lines = [f"{'what':28s} {'N':>9s} {'seconds':>10s} {'us/particle':>12s}  detail"]
    for r in records:
        lines.append(f"{r.what:28s} {r.n:9d} {r.seconds:10.4f} {r.per_particle_us:12.3f}  {r.detail}")
    return "\n".join(lines)


def records_as_dicts(records: Sequence[BenchRecord]) -> list[dict]:
    return [asdict(r) for r in records]
