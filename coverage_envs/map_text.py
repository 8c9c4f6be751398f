"""The text side of map files, below :class:`~coverage_envs.grid_map.GridMap`: rows of symbols
to an obstacle array, with errors that name the source, the line and the column.

:mod:`coverage_envs.grid_map` (``GridMap.from_ascii``) and :mod:`coverage_envs.map_io` (the file
formats) both read text through here, so neither imports the other's parsers.
"""

from __future__ import annotations

import numpy as np

ASCII_FREE = frozenset(".")
ASCII_BLOCKED = frozenset("#@")


class MapFormatError(ValueError):
    """A map file or string that cannot be parsed; the message names file, line and column."""


def rows_to_array(
    lines: list[str], first_line: int, free: frozenset[str], blocked: frozenset[str], source: str
) -> np.ndarray:
    """Turn text rows into a boolean obstacle array, checking symbols and row lengths."""
    if not lines:
        raise MapFormatError(f"{source}: the map has no rows")
    width = len(lines[0])
    if width == 0:
        raise MapFormatError(f"{source}, line {first_line}: the first map row is empty")
    allowed = free | blocked
    for index, line in enumerate(lines):
        line_no = first_line + index
        if len(line) != width:
            raise MapFormatError(
                f"{source}, line {line_no}: row {index} has {len(line)} columns, expected {width} (ragged rows)"
            )
        for col, char in enumerate(line):
            if char not in allowed:
                raise MapFormatError(
                    f"{source}, line {line_no}, column {col + 1}: unknown map symbol {char!r} "
                    f"(free: {''.join(sorted(free))!r}, blocked: {''.join(sorted(blocked))!r})"
                )
    codes = np.frombuffer("".join(lines).encode("ascii"), dtype=np.uint8).reshape(len(lines), width)
    blocked_codes = np.frombuffer("".join(sorted(blocked)).encode("ascii"), dtype=np.uint8)
    return np.isin(codes, blocked_codes)


def ascii_obstacles(text: str, source: str = "<string>") -> np.ndarray:
    """The obstacle array of a plain ASCII map: ``.`` free, ``#`` or ``@`` blocked, one line per
    row; blank lines at the start or end are ignored."""
    lines = text.splitlines()
    first = 0
    while first < len(lines) and not lines[first].strip():
        first += 1
    rows = [line.rstrip() for line in lines[first:]]
    while rows and not rows[-1]:
        rows.pop()
    return rows_to_array(rows, first + 1, ASCII_FREE, ASCII_BLOCKED, source)
