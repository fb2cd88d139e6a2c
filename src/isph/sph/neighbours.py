"""Neighbour search: a compiled cell-linked list that returns CSR neighbour lists.

Row ``i`` of a :class:`NeighbourList` holds every particle ``j`` (``i`` itself
included) with ``|r_i - r_j|^2 < radius^2``; pairs exactly at the support radius
are excluded, which is harmless because every kernel vanishes there. A search
may give rows to the first particles only (``n_rows``): the others are then
neighbours only, with empty rows. Pair vectors follow the notation of
docs/method.md §1.3, ``r_ij = r_i - r_j``.

The search bins particles into square cells of side >= radius (counting sort),
then makes two passes over the particles in parallel: one counts the
neighbours of each particle, the other fills the CSR arrays. Both passes use
the same distance test, so counts and fills agree exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

#: Largest number of cells the grid may have per particle; sparse sets get coarser cells.
_MAX_CELLS_PER_PARTICLE = 4


@dataclass(frozen=True)
class NeighbourList:
    """CSR neighbour lists with per-pair geometry.

    Attributes:
        offsets: (N+1,) int64 row offsets; row i is ``offsets[i]:offsets[i+1]``.
        indices: (nnz,) int32 neighbour indices ``j`` (self included).
        xij, yij: (nnz,) components of ``r_i - r_j`` (m).
        rij: (nnz,) distances ``|r_i - r_j|`` (m).
        radius: the search radius (m).
    """

    offsets: np.ndarray
    indices: np.ndarray
    xij: np.ndarray
    yij: np.ndarray
    rij: np.ndarray
    radius: float

    @property
    def n(self) -> int:
        """Number of particles (rows)."""
        return self.offsets.shape[0] - 1

    @property
    def nnz(self) -> int:
        """Number of stored pairs."""
        return self.indices.shape[0]

    def counts(self) -> np.ndarray:
        """Neighbours per particle, self included."""
        return np.diff(self.offsets)

    def row_of_pairs(self) -> np.ndarray:
        """The row index ``i`` of every stored pair (length nnz)."""
        return np.repeat(np.arange(self.n, dtype=np.int32), self.counts())


@numba.njit(cache=True)
def _bin_particles(x, y, x0, y0, cell, nx, ny):
    """Counting sort of particles into cells; returns (cell_of, cell_start, sorted_ids)."""
    n = x.shape[0]
    ncell = nx * ny
    cell_of = np.empty(n, dtype=np.int64)
    counts = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cx = min(int((x[i] - x0) / cell), nx - 1)
        cy = min(int((y[i] - y0) / cell), ny - 1)
        c = cy * nx + cx
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    cell_start = counts.copy()
    fill = counts[:-1].copy()
    sorted_ids = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        sorted_ids[fill[c]] = i
        fill[c] += 1
    return cell_of, cell_start, sorted_ids


#: indices are cast to unsigned in the hot loops: Numba then skips its negative-index wrap-around
#: test (the search ran at 32 ns per pair with signed indices)
_U = numba.uint64


@numba.njit(cache=True, parallel=True)
def _count_pass(xs, ys, r2max, cell_of, cell_start, sorted_ids, nx, ny, n_rows, counts):
    """Neighbours of every particle i < n_rows (0 for the others); particles visited in cell order
    for locality. The same scan of the 3 x 3 cells as :func:`_fill_pass`, but a count with no store:
    it vectorises, and scanning through the fill's branch-free buffer instead made the whole search
    10-15% slower (measured 2026-12-20)."""
    n = xs.shape[0]
    for s in numba.prange(n):
        i = sorted_ids[_U(s)]
        if i >= n_rows:
            counts[_U(i)] = 0
            continue
        c = cell_of[_U(i)]
        cx = c % nx
        cy = c // nx
        xi = xs[_U(s)]
        yi = ys[_U(s)]
        k = 0
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                g = gy * nx + gx
                for t in range(cell_start[_U(g)], cell_start[_U(g + 1)]):
                    dx = xi - xs[_U(t)]
                    dy = yi - ys[_U(t)]
                    if dx * dx + dy * dy < r2max:
                        k += 1
        counts[_U(i)] = k


#: particles per work chunk of the fill pass (each chunk has its own candidate buffer)
_FILL_CHUNK = 256


@numba.njit(cache=True, parallel=True)
def _fill_pass(xs, ys, x, y, r2max, cell_of, cell_start, sorted_ids, nx, ny, n_rows, offsets, indices, xij, yij,
               rij, max_count):
    """Write the CSR rows counted by :func:`_count_pass` (same test), each row sorted by index, then the
    pair geometry of the sorted row (r_i - r_j from the input arrays, the same values the sorted copies
    give). A row's candidates are kept branch-free (each is written to the chunk's buffer and kept when
    it passes the test: a taken-or-not branch on every candidate cost more than the test) and placed by
    rank (:func:`_place_by_rank`). Rows are filled in index order, so the CSR arrays are written
    front to back (in cell order the writes jumped: 10-15% slower at 3e5 particles, docs/performance.md)."""
    n_chunks = (n_rows + _FILL_CHUNK - 1) // _FILL_CHUNK
    for ch in numba.prange(n_chunks):
        buf = np.empty(max_count + 1, dtype=np.int32)
        for i in range(ch * _FILL_CHUNK, min(n_rows, (ch + 1) * _FILL_CHUNK)):
            c = cell_of[_U(i)]
            cx = c % nx
            cy = c // nx
            xi = x[_U(i)]
            yi = y[_U(i)]
            k = 0
            for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                    g = gy * nx + gx
                    for t in range(cell_start[_U(g)], cell_start[_U(g + 1)]):
                        dx = xi - xs[_U(t)]
                        dy = yi - ys[_U(t)]
                        buf[_U(k)] = sorted_ids[_U(t)]  # slot k is overwritten unless kept
                        k += dx * dx + dy * dy < r2max
            lo = offsets[_U(i)]
            _place_by_rank(buf, k, indices, lo)
            for q in range(lo, lo + k):
                j = indices[_U(q)]
                dx = xi - x[_U(j)]
                dy = yi - y[_U(j)]
                xij[_U(q)] = dx
                yij[_U(q)] = dy
                rij[_U(q)] = np.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True)
def _place_by_rank(buf, k, indices, lo):
    """indices[lo + r] = buf[a], r the number of entries of buf[:k] below buf[a]: the row sorted (its
    indices are distinct) with k^2 branch-free comparisons and no data movement. Rows hold ~20 entries
    in up to nine ascending runs (one per cell); on the dam break's rows an insertion sort cost more (its
    data-dependent branches mispredict), on the nearly sorted rows of a fresh 3e5 lattice less
    (docs/performance.md). Sorted rows make every pair loop read its neighbours' data in
    increasing address order: the AMG V-cycle on the PPE matrix ran 1.52 ms with rows in cell order and
    1.19 ms with sorted rows (7,800 unknowns)."""
    for a in range(k):
        v = buf[_U(a)]
        r = 0
        for b in range(k):
            r += buf[_U(b)] < v
        indices[_U(lo + r)] = v


def _grid(x: np.ndarray, y: np.ndarray, radius: float) -> tuple[float, float, float, int, int]:
    """Cell grid covering the particles: origin, cell size (>= radius) and shape."""
    x0, x1 = float(x.min()), float(x.max())
    y0, y1 = float(y.min()), float(y.max())
    cell = float(radius)
    max_cells = max(_MAX_CELLS_PER_PARTICLE * x.shape[0], 1024)
    while True:
        nx = int((x1 - x0) / cell) + 1
        ny = int((y1 - y0) / cell) + 1
        if nx * ny <= max_cells:
            return x0, y0, cell, nx, ny
        cell *= 2.0  # coarser cells stay correct: a 3x3 block still covers the radius


def find_neighbours(positions: np.ndarray, radius: float, n_rows: int | None = None) -> NeighbourList:
    """All pairs closer than ``radius`` (self pairs included), as CSR lists, each row sorted by index.

    Args:
        positions: (N, 2) particle positions (m).
        radius: search radius (m), typically the kernel support 2h.
        n_rows: only the first ``n_rows`` particles get their row (default: all); the others are
            neighbours only and their rows are empty. The solver leaves out the dummy particles,
            whose rows no sum reads (a fifth of the dam break's particles).
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 2:
        raise ValueError(f"positions must have shape (N, 2), got {positions.shape}")
    if not np.isfinite(radius) or radius <= 0.0:
        raise ValueError(f"search radius must be positive and finite, got {radius}")
    n = positions.shape[0]
    if n == 0:
        empty_f = np.empty(0, dtype=np.float64)
        return NeighbourList(np.zeros(1, np.int64), np.empty(0, np.int32), empty_f, empty_f, empty_f, radius)
    if not np.all(np.isfinite(positions)):
        raise ValueError("positions contain non-finite values")
    n_rows = n if n_rows is None else int(n_rows)
    if not 0 <= n_rows <= n:
        raise ValueError(f"n_rows must be between 0 and the {n} particles, got {n_rows}")
    x = np.ascontiguousarray(positions[:, 0])
    y = np.ascontiguousarray(positions[:, 1])
    x0, y0, cell, nx, ny = _grid(x, y, radius)
    cell_of, cell_start, sorted_ids = _bin_particles(x, y, x0, y0, cell, nx, ny)
    xs = x[sorted_ids]
    ys = y[sorted_ids]
    r2max = float(radius) ** 2
    counts = np.empty(n, dtype=np.int64)
    _count_pass(xs, ys, r2max, cell_of, cell_start, sorted_ids, nx, ny, n_rows, counts)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    nnz = int(offsets[-1])
    indices = np.empty(nnz, dtype=np.int32)
    xij = np.empty(nnz, dtype=np.float64)
    yij = np.empty(nnz, dtype=np.float64)
    rij = np.empty(nnz, dtype=np.float64)
    _fill_pass(xs, ys, x, y, r2max, cell_of, cell_start, sorted_ids, nx, ny, n_rows, offsets, indices, xij, yij,
               rij, int(counts.max()))
    return NeighbourList(offsets, indices, xij, yij, rij, float(radius))


def brute_force_neighbours(positions: np.ndarray, radius: float) -> list[set[int]]:
    """Reference for tests: the neighbour set of every particle by an O(N^2) scan."""
    positions = np.asarray(positions, dtype=np.float64)
    out = []
    r2max = float(radius) ** 2
    for i in range(positions.shape[0]):
        d = positions[i] - positions
        d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
        out.append(set(np.flatnonzero(d2 < r2max).tolist()))
    return out
