"""Argument types and path checks shared by the ``coverage-envs`` sub-commands.

argparse reports a failure of a ``type=`` check as ``argument --flag: must be ...``, naming the
flag; the path checks run before any long work starts.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import tempfile
from collections.abc import Sequence
from pathlib import Path


def _parse_int(text: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None


def _parse_float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    value = _parse_int(text, "a positive integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def positive_int_list(text: str) -> tuple[int, ...]:
    """Comma-separated integers >= 1, at least one, none twice (``2,4``)."""
    values = tuple(positive_int(part.strip()) for part in text.split(","))
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"must not repeat a value, got {text!r}")
    return values


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    value = _parse_int(text, "a non-negative integer")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _parse_float(text, "a positive number")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _parse_float(text, "a non-negative number")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative number, got {text}")
    return value


def unit_interval(text: str) -> float:
    """A number in ``(0, 1]`` (e.g. a discount factor)."""
    value = _parse_float(text, "a number in (0, 1]")
    if not 0 < value <= 1:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1], got {text}")
    return value


def output_path(text: str) -> Path:
    """A non-empty path (``--out ""`` would silently mean the current directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a path, got an empty string")
    return Path(text)


def writable_dir(path: str | Path, flag: str = "--out") -> Path:
    """Create ``path`` (with its parents) and check that files can be written into it, before
    any long work; a :class:`ValueError` naming ``flag`` says what is wrong otherwise."""
    target = Path(path)
    if not str(path).strip():
        raise ValueError(f"{flag} is empty: name an output directory")
    blocker = next((p for p in (target, *target.parents) if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        raise ValueError(f"{flag} {target}: {blocker} is a file, not a directory")
    try:
        target.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=target):
            pass
    except OSError as error:
        raise ValueError(f"{flag} {target} is not a writable directory ({error.strerror or error})") from None
    return target


def writable_file(path: str | Path, suffixes: tuple[str, ...], flag: str = "--out") -> Path:
    """Check an output file path up front: one of ``suffixes`` (e.g. ``(".gif",)``), not a
    directory, in a writable directory (created if missing)."""
    target = Path(path)
    if target.suffix.lower() not in suffixes:
        raise ValueError(f"{flag} {target}: the file name must end in {' or '.join(suffixes)}")
    if target.is_dir():
        raise ValueError(f"{flag} {target} is a directory; name a {' or '.join(suffixes)} file")
    writable_dir(target.parent if str(target.parent) else Path("."), flag)
    if target.exists() and not os.access(target, os.W_OK):
        raise ValueError(f"{flag} {target} exists and is not writable")
    return target


#: Flags whose values may start with ``-`` (a negative row in ``--starts "-1,2"``): argparse
#: would read such a value as an option, so ``main`` joins them as ``--flag=value``.
NEGATIVE_VALUE_FLAGS = ("--starts", "--seeds")
_NEGATIVE_VALUE = re.compile(r"^-\s*\d")


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """``["--starts", "-1,-1"]`` -> ``["--starts=-1,-1"]`` for :data:`NEGATIVE_VALUE_FLAGS`, so
    the value reaches the command's own check (argparse alone says "expected one argument")."""
    joined: list[str] = []
    items = list(argv)
    k = 0
    while k < len(items):
        item = items[k]
        if item in NEGATIVE_VALUE_FLAGS and k + 1 < len(items) and _NEGATIVE_VALUE.match(items[k + 1]):
            joined.append(f"{item}={items[k + 1]}")
            k += 2
            continue
        joined.append(item)
        k += 1
    return joined
