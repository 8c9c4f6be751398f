"""Time of the turn bound's rank cover (a maximum bipartite matching) against map size.

``python benchmarks/lower_bound_timing.py [--sizes 256,512,1024] [--reference]``: for maps
``random-S-S-10`` and ``random-S-S-30`` (seed 0), the seconds of
:func:`coverage_envs.lower_bounds.rank_cover_size` (degree-one peeling + Dinic's maximum flow)
and, with ``--reference``, of scipy's Hopcroft-Karp on the same graph (same size: checked).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from coverage_envs.lower_bounds import rank_cover_size, row_run_ids
from coverage_envs.map_generators import generator_from_spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="256,512,1024", help="comma list of map sizes (default: %(default)s)")
    parser.add_argument("--reference", action="store_true", help="also time scipy's Hopcroft-Karp")
    args = parser.parse_args()
    print("| map | cells | rank cover | s | Hopcroft-Karp s |")
    print("|---|---:|---:|---:|---:|")
    for obstacles in (10, 30):
        for size in (int(s) for s in args.sizes.split(",")):
            cells = generator_from_spec(f"random-{size}-{size}-{obstacles}")(np.random.default_rng(0)).free
            start = time.perf_counter()
            ranks = rank_cover_size(cells)
            seconds = time.perf_counter() - start
            reference = "-"
            if args.reference:
                row_ids, n_rows = row_run_ids(cells)
                col_ids_t, n_cols = row_run_ids(cells.T)
                graph = csr_matrix(
                    (np.ones(int(cells.sum()), dtype=np.int8), (row_ids[cells], col_ids_t.T[cells])),
                    shape=(n_rows, n_cols),
                )
                start = time.perf_counter()
                matched = int(np.count_nonzero(maximum_bipartite_matching(graph, perm_type="column") >= 0))
                reference = f"{time.perf_counter() - start:.2f}"
                assert matched == ranks, (matched, ranks)
            print(f"| random-{size}-{size}-{obstacles} | {int(cells.sum())} | {ranks} | {seconds:.2f} | {reference} |")


if __name__ == "__main__":
    main()
