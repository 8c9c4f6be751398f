"""``benchmarks/inference_cost.py`` on a tiny map: every part of the table, its file and its refusals."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks import inference_cost


def test_the_observation_sets_add_each_group_of_the_model_to_the_base() -> None:
    settings = {
        "view_radius": 5,
        "global_context": True,
        "work_distance": True,
        "pooled_scales": [],
        "teammates": False,
    }
    sets = dict(inference_cost.observation_sets(settings))
    base = sets.pop("base (view_radius 5: obstacles, coverage, robots, heading)")
    assert base == {
        "view_radius": 5,
        "global_context": False,
        "work_distance": False,
        "pooled_scales": (),
        "teammates": False,
    }
    assert sets == {
        "+ global_context": {**base, "global_context": True},
        "+ work_distance": {**base, "work_distance": True},
        inference_cost.ALL: settings,
    }


def test_a_tiny_run_writes_the_table_and_keeps_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cost.md"
    args = ["--sizes", "8", "--robots", "2", "--max-steps", "12", "--rounds", "1", "--out", str(out)]
    assert inference_cost.main(args) == 0
    text = out.read_text()
    for part in (
        "| greedy: decision | ",
        "| learned: decision (all of act) |",
        "| + region_distance |",
        "| network forward",
        "| rest of act",
        "| of which: collision-free resolution",
    ):
        assert part in text
    assert "load average" in text and (tmp_path / "cost.md.manifest.json").is_file()
    with pytest.raises(SystemExit):  # an earlier result is kept unless --overwrite
        inference_cost.main(args)
    assert "pass --overwrite to replace it" in capsys.readouterr().err and out.read_text() == text
    with pytest.raises(SystemExit):
        inference_cost.main(["--sizes", "8,x", "--out", str(tmp_path / "other.md")])
    assert "--sizes: expected a comma list of integers" in capsys.readouterr().err
