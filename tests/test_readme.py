"""The Python examples of the README and of docs/ run as written (they are the first code a user copies)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCKS = [
    (page.relative_to(ROOT).as_posix(), index, block)
    for page in PAGES
    for index, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.DOTALL))
]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_the_readme_has_python_examples() -> None:
    assert sum(1 for page, _, _ in BLOCKS if page == "README.md") >= 1
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize(("page", "index", "block"), BLOCKS, ids=[f"{p}-{i + 1}" for p, i, _ in BLOCKS])
def test_python_example_runs(page: str, index: int, block: str) -> None:
    exec(compile(block, f"{page} python block {index + 1}", "exec"), {"__name__": "readme_example"})


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_relative_links_resolve(page: Path) -> None:
    """Every relative link of a page points to a file of the repository (the split into docs/ keeps them)."""
    missing = [
        target
        for target in LINK.findall(page.read_text())
        if "://" not in target and not (page.parent / target).exists()
    ]
    assert not missing, f"{page.name} links to missing files: {missing}"
