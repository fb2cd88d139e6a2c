"""The classical AMG set-up with the compiled interpolation (isph.solver.ruge_stuben) against pyamg's own,
interleaved, on a PPE matrix of the dam break at about N particles (docs/performance.md, "A compiled
classical interpolation"). Also checks that both give the same bits.

    NUMBA_NUM_THREADS=1 python benchmarks/amg_setup/compare_setup.py 10000 300000
"""

import sys
import time

import numpy as np
import pyamg
import scipy.sparse as sp

from isph.bench import _dam_break_for
from isph.setup.initial_state import build_particles
from isph.solver import amg
from isph.solver.stepping import Model, StageTimer, step


def ppe_matrix(n_target: int, steps: int = 5) -> sp.csr_matrix:
    """The set-up's input (the matrix without its couplings to fixed unknowns) at the dam break's step ``steps``."""
    case = _dam_break_for(n_target)
    ps, model, seen = build_particles(case), Model.from_case(case), []
    solve = model.pressure.solve

    def capture(A, *args, **kwargs):
        seen.append(A.copy())
        return solve(A, *args, **kwargs)

    model.pressure.solve = capture
    for _ in range(steps):
        step(ps, model, case.time.dt, StageTimer())
    A = seen[-1]
    A.sum_duplicates()
    return amg.without_fixed_couplings(A)


def _same(a, b) -> bool:
    a, b = sp.csr_matrix(a), sp.csr_matrix(b)
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("indptr", "indices", "data"))


def main(sizes: list[int], repeats: int = 9) -> None:
    for n in sizes:
        A = ppe_matrix(n)
        ours, theirs = amg.build_pyamg(A, "ruge_stuben"), pyamg.ruge_stuben_solver(A, max_coarse=300)
        same = len(ours.levels) == len(theirs.levels) and all(
            _same(getattr(a, k), getattr(b, k)) for a, b in zip(ours.levels, theirs.levels) for k in ("A", "P", "R")
            if hasattr(b, k))
        t = {"pyamg": [], "compiled": []}
        for k in range(repeats):
            for name in (("pyamg", "compiled") if k % 2 == 0 else ("compiled", "pyamg")):
                t0 = time.perf_counter()
                if name == "pyamg":
                    pyamg.ruge_stuben_solver(A, max_coarse=300)
                else:
                    amg.build_pyamg(A, "ruge_stuben")
                t[name].append(time.perf_counter() - t0)
        p, c = np.array(t["pyamg"]), np.array(t["compiled"])
        print(f"{A.shape[0]:8d} unknowns: pyamg {np.median(p) * 1e3:7.1f} ms, compiled {np.median(c) * 1e3:7.1f} ms "
              f"(medians of {repeats}; paired ratio {np.median(c / p):.2f}); same A, P, R on every level: {same}")


if __name__ == "__main__":
    main([int(float(a)) for a in sys.argv[1:]] or [10_000, 100_000])
