"""Small ASCII maps shared by the environment tests (non-square on purpose)."""

from __future__ import annotations

from coverage_envs import GridMap

#: 7 rows x 13 cols: axis mistakes (row/col swaps) show only on a non-square map.
NON_SQUARE = GridMap.from_ascii(
    """
.............
..##.....#...
..##.........
.......###...
.#...........
.#.....#.....
.............
""",
    name="non-square-7-13",
)

#: An obstacle-free 5 x 8 map.
EMPTY_5_8 = GridMap.from_ascii("\n".join(["." * 8] * 5), name="empty-5-8")

#: A corridor 1 x 6 (robots can only meet head-on).
CORRIDOR = GridMap.from_ascii("......", name="corridor")

#: Two free areas that do not touch: the right one is unreachable from the left.
SPLIT = GridMap.from_ascii(
    """
...#..
...#..
...#..
""",
    name="split",
)
