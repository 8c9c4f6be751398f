"""Leaderboard maths on hand-made rows: completion, t-intervals, per-episode ratios to the expert."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.leaderboard import leaderboard, leaderboard_markdown, mean_interval, write_leaderboard_png


def _row(
    policy: str, seed: int, makespan: float, coverage: float = 1.0, map_name: str = "m", robots: int = 2
) -> dict[str, Any]:
    return {
        "policy": policy,
        "map": map_name,
        "robots": robots,
        "seed": seed,
        "makespan": makespan,
        "coverage_rate": coverage,
    }


def _entry(entries: list[dict[str, Any]], policy: str, map_name: str = "m", robots: int = 2) -> dict[str, Any]:
    return next(e for e in entries if (e["policy"], e["map"], e["robots"]) == (policy, map_name, robots))


def test_t_interval_of_three_values() -> None:
    mean, low, high = mean_interval([1.0, 2.0, 3.0])
    t_975_2 = 4.302652729911275  # Student t, 2 degrees of freedom, 97.5 % quantile
    half = t_975_2 * 1.0 / math.sqrt(3)  # sample std 1
    assert mean == 2.0
    assert low == pytest.approx(2.0 - half) and high == pytest.approx(2.0 + half)


def test_interval_edge_cases() -> None:
    assert mean_interval([5.0])[0] == 5.0 and all(math.isnan(v) for v in mean_interval([5.0])[1:])
    assert mean_interval([4.0, 4.0, 4.0]) == (4.0, 4.0, 4.0)
    assert all(math.isnan(v) for v in mean_interval([]))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(1.0, 1000.0), min_size=2, max_size=30))
def test_interval_holds_the_mean(values: list[float]) -> None:
    mean, low, high = mean_interval(values)
    assert low <= mean + 1e-9 and mean <= high + 1e-9
    assert min(values) - 1e-9 <= mean <= max(values) + 1e-9


def test_ratio_is_the_mean_of_per_episode_ratios_and_completion_counts_full_coverage() -> None:
    rows = [
        _row("expert", 0, 10.0),
        _row("expert", 1, 20.0),
        _row("greedy", 0, 20.0),
        _row("greedy", 1, 30.0, coverage=0.9),
        _row("greedy", 2, 99.0),  # no expert episode for seed 2: in the makespan, not the ratio
    ]
    entries = leaderboard(rows)
    greedy = _entry(entries, "greedy")
    assert greedy["episodes"] == 3 and greedy["ratio_episodes"] == 2
    assert greedy["ratio"] == pytest.approx((2.0 + 1.5) / 2)  # not (20 + 30) / (10 + 20)
    assert greedy["complete"] == pytest.approx(2 / 3)
    assert greedy["makespan"] == pytest.approx((20 + 30 + 99) / 3)
    expert = _entry(entries, "expert")
    assert expert["ratio"] == 1.0 and expert["ratio_low"] == expert["ratio_high"] == 1.0
    overall = _entry(entries, "greedy", "all", 0)
    assert overall["episodes"] == 3 and overall["ratio"] == greedy["ratio"]


def test_groups_are_per_map_and_robot_count_and_pair_by_seed() -> None:
    rows = [
        _row("expert", 0, 10.0, map_name="a", robots=2),
        _row("expert", 0, 40.0, map_name="a", robots=4),
        _row("expert", 0, 50.0, map_name="b", robots=2),
        _row("learned", 0, 15.0, map_name="a", robots=2),
        _row("learned", 0, 60.0, map_name="a", robots=4),
        _row("learned", 0, 50.0, map_name="b", robots=2),
    ]
    entries = leaderboard(rows)
    assert _entry(entries, "learned", "a", 2)["ratio"] == 1.5
    assert _entry(entries, "learned", "a", 4)["ratio"] == 1.5
    assert _entry(entries, "learned", "b", 2)["ratio"] == 1.0
    overall = _entry(entries, "learned", "all", 0)
    assert overall["ratio"] == pytest.approx(4.0 / 3) and overall["episodes"] == 3


def test_markdown_and_png(tmp_path: Path) -> None:
    rows = [_row("expert", s, 10.0 + s) for s in range(3)] + [_row("greedy", s, 12.0 + 2 * s) for s in range(3)]
    entries = leaderboard(rows)
    text = leaderboard_markdown(entries, "t", reference_added=True, families={"m": "my family"})
    assert "expert (reference)" in text and "was not among the policies asked for" in text
    assert "my family (`m`)" in text
    greedy = _entry(entries, "greedy")
    assert f"{greedy['ratio']:.2f} [{greedy['ratio_low']:.2f}, {greedy['ratio_high']:.2f}]" in text
    single = leaderboard_markdown(leaderboard([_row("expert", 0, 7.0)]), "one")
    assert "| 7.0 | 1.00 |" in single  # one episode: a mean without an interval
    assert "| expert | 1 | 100.0 | 1.00 | – |" in single  # rows without collisions: none claimed
    blocked = leaderboard([{**_row("greedy", s, 9.0), "collisions": 2 * s} for s in range(3)])
    assert _entry(blocked, "greedy", "all", 0)["collisions"] == 2.0
    assert "| collisions / episode |" in text and "| 2.00 |" in leaderboard_markdown(blocked, "b")
    png = write_leaderboard_png(entries, tmp_path / "board.png", "t")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_summary_picture_compares_with_the_expert_when_it_ran(tmp_path, monkeypatch) -> None:
    """summary.png draws makespan over the expert's (the leaderboard's bars) when the expert is
    among the rows, and raw makespans only without it."""
    from baselines import report

    drawn: list[str] = []
    monkeypatch.setattr(report, "write_leaderboard_png", lambda entries, path, *a, **k: drawn.append("ratio") or path)
    rows = [
        {"policy": policy, "map": "m", "robots": 2, "seed": seed, "makespan": makespan, "coverage_rate": 1.0}
        for policy, makespan in (("expert", 100.0), ("random", 5000.0))
        for seed in (0, 1)
    ]
    summary = [
        {"policy": p, "map": "m", "robots": 2, "makespan": m, "makespan_std": 0.0, "coverage_rate": 1.0}
        | {"complete": 1.0}
        for p, m in (("expert", 100.0), ("random", 5000.0))
    ]
    report.write_summary_png(summary, tmp_path / "a.png", rows=rows)
    assert drawn == ["ratio"]
    report.write_summary_png(summary, tmp_path / "b.png", rows=[r for r in rows if r["policy"] != "expert"])
    assert drawn == ["ratio"] and (tmp_path / "b.png").is_file()
