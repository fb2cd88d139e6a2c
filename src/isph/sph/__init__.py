"""Layer 1, SPH foundations: kernels, neighbour lists (CSR), the particle set and plane geometry.

May import: numpy, numba and :mod:`isph.errors` only - no other isph layer. Everything above is
built on these four modules (docs/method.md §2).
"""
