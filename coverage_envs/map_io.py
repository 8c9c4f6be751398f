"""Loading and saving grid maps: MovingAI ``.map``, plain ASCII and ``.npy`` files.

MovingAI format (N. Sturtevant, "Benchmarks for Grid-Based Pathfinding", 2012)::

    type octile
    height H
    width W
    map
    H rows of W characters      # '.', 'G', 'S' passable; '@', 'O', 'T', 'W' blocked

Plain ASCII: one line per row, ``.`` free, ``#`` or ``@`` blocked; blank lines at the start
or end are ignored. Errors name the file, the line and the column of what is wrong.
"""

from __future__ import annotations

import os
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np

from coverage_envs.grid_map import GridMap
from coverage_envs.map_text import MapFormatError, ascii_obstacles, rows_to_array

MOVINGAI_FREE = frozenset(".GS")
MOVINGAI_BLOCKED = frozenset("@OTW")


def parse_movingai(text: str, source: str = "<string>", name: str = "") -> GridMap:
    """Parse the text of a MovingAI ``.map`` file."""
    lines = text.splitlines()
    header: dict[str, str] = {}
    map_line = None
    for index, raw in enumerate(lines):
        line = raw.strip()
        if not line:
            continue
        if line.lower() == "map":
            map_line = index
            break
        key, *value_parts = line.split(maxsplit=1)  # any whitespace separates key and value
        value = value_parts[0] if value_parts else ""
        if key.lower() not in ("type", "height", "width"):
            raise MapFormatError(
                f"{source}, line {index + 1}: unexpected header line {raw!r} "
                "(expected 'type', 'height', 'width', then 'map')"
            )
        header[key.lower()] = value.strip()
    if map_line is None:
        raise MapFormatError(f"{source}: no 'map' line: not a MovingAI map")
    dims: dict[str, int] = {}
    for key in ("height", "width"):
        if key not in header:
            raise MapFormatError(f"{source}: the header has no '{key}' line")
        try:
            dims[key] = int(header[key])
        except ValueError:
            raise MapFormatError(f"{source}: '{key} {header[key]}' is not an integer") from None
        if dims[key] <= 0:
            raise MapFormatError(f"{source}: {key} must be positive, got {dims[key]}")
    # Trailing whitespace (spaces, tabs, a CR of CRLF files) is never a map symbol.
    rows = [line.rstrip() for line in lines[map_line + 1 :]]
    while rows and not rows[-1]:
        rows.pop()
    if len(rows) != dims["height"]:
        raise MapFormatError(f"{source}: the header says height {dims['height']} but {len(rows)} map rows follow")
    array = rows_to_array(rows, map_line + 2, MOVINGAI_FREE, MOVINGAI_BLOCKED, source)
    if array.shape[1] != dims["width"]:
        raise MapFormatError(
            f"{source}, line {map_line + 2}: rows have {array.shape[1]} columns but the header "
            f"says width {dims['width']}"
        )
    return GridMap(array, name=name)


def parse_ascii(text: str, source: str = "<string>", name: str = "") -> GridMap:
    """Parse a plain ASCII map: ``.`` free, ``#`` or ``@`` blocked, one line per row."""
    return GridMap(ascii_obstacles(text, source), name=name)


def bundled_map_names() -> list[str]:
    """Names of the maps shipped with the package, sorted."""
    folder = resources.files("coverage_envs") / "maps"
    return sorted(p.name[: -len(".map")] for p in folder.iterdir() if p.name.endswith(".map"))


def _read_file(path: Path, name: str) -> GridMap:
    if not path.is_file():
        raise FileNotFoundError(f"map file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            array = np.load(path, allow_pickle=False)
        except (ValueError, EOFError, OSError, zipfile.BadZipFile) as error:  # EOFError: an empty file
            raise MapFormatError(f"{path}: not a plain .npy array ({error or type(error).__name__})") from None
        if not isinstance(array, np.ndarray):  # a .npz archive renamed .npy
            array.close()
            raise MapFormatError(f"{path}: not a plain .npy array (an .npz archive of several arrays)")
        if array.ndim != 2:
            raise MapFormatError(f"{path}: expected a 2-D (rows, cols) array, got shape {array.shape}")
        if array.dtype != np.bool_ and not np.isin(array, (0, 1)).all():
            raise MapFormatError(f"{path}: expected a boolean (or 0/1) obstacle array")
        if array.size == 0:
            raise MapFormatError(f"{path}: the array is empty (shape {array.shape}); a map needs a row and a column")
        return GridMap(array.astype(bool), name=name)
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError as error:
        raise MapFormatError(f"{path}: not an ASCII text map (byte {error.start})") from None
    first = next((line.strip().lower() for line in text.splitlines() if line.strip()), "")
    if suffix == ".map" or first.startswith("type "):
        return parse_movingai(text, source=str(path), name=name)
    return parse_ascii(text, source=str(path), name=name)


def load_map(source: str | os.PathLike[str] | GridMap) -> GridMap:
    """Load a map from a bundled name, a file path or an existing :class:`GridMap`.

    Args:
        source: A :class:`GridMap` (returned as is), the name of a bundled map such as
            ``"room-32-32-4"`` or ``"paper-a"`` (see :func:`bundled_map_names`), or the path
            of a ``.map`` (MovingAI), ``.npy`` or plain ASCII file.

    Raises:
        FileNotFoundError: when ``source`` is neither a bundled name nor an existing file.
        MapFormatError: when the file cannot be parsed (the message names line and column).
    """
    if isinstance(source, GridMap):
        return source
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"map must be a bundled name, a path or a GridMap, got {type(source).__name__}")
    text = os.fspath(source)
    path = Path(text)
    if path.is_file():
        return _read_file(path, name=path.stem)
    names = bundled_map_names()
    if text in names:
        resource = resources.files("coverage_envs") / "maps" / f"{text}.map"
        return parse_movingai(resource.read_text(encoding="ascii"), source=f"bundled map {text}", name=text)
    raise FileNotFoundError(f"no map file {text!r} and no bundled map of that name; bundled maps: {', '.join(names)}")


def save_map(grid_map: GridMap, path: str | os.PathLike[str]) -> Path:
    """Write ``grid_map`` to ``path``; the suffix picks the format (``.map``, ``.npy``, else ASCII)."""
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix == ".npy":
        np.save(target, np.asarray(grid_map.obstacles, dtype=bool), allow_pickle=False)
    elif suffix == ".map":
        header = f"type octile\nheight {grid_map.rows}\nwidth {grid_map.cols}\nmap\n"
        target.write_text(header + grid_map.to_ascii() + "\n", encoding="ascii")
    else:
        target.write_text(grid_map.to_ascii() + "\n", encoding="ascii")
    return target
