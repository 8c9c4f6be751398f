"""Compiled kernels (numba) of the walks' sequential loops: an optional speed-up, same results.

Each module holds one loop that a profile showed to dominate the expert's walks at scale and
that cannot be vectorised (every step depends on the one before): flat integer arrays in, flat
arrays out. The pure-Python code in :mod:`planners.walks` and :mod:`planners.paper` stays the
reference; a kernel is used only when :func:`planners.kernels.jit.enabled` (numba importable and
``COVERAGE_ENVS_NUMBA`` not ``0``), and the tests compare both paths on random territories.
See ``docs/scale-kernels.md``.
"""
