"""The inference-cost table of an evaluation (:mod:`baselines.inference_cost`) and the decision
time each episode row records."""

from __future__ import annotations

import math

import pytest

from baselines.evaluation import decision_ms_per_step, run_episode, summarize
from baselines.inference_cost import inference_cost, inference_cost_markdown
from baselines.registry import make_policy
from baselines.report import summary_markdown
from coverage_envs.grid_coverage_v0 import parallel_env
from tests.env_maps import NON_SQUARE


def _row(policy: str, seed: int, episode: float, planning: float, decision: float, steps: int) -> dict:
    return {
        "policy": policy,
        "map": "m",
        "robots": 2,
        "seed": seed,
        "episode_seconds": episode,
        "planning_seconds": planning,
        "decision_seconds": decision,
        "steps": steps,
    }


ROWS = [
    _row("greedy", 0, 1.0, 0.0, 0.5, 100),
    _row("greedy", 1, 2.0, 0.0, 1.0, 200),
    _row("expert", 0, 3.0, 2.5, 0.1, 50),
    _row("expert", 1, 8.0, 7.0, 0.2, 100),
    _row("learned", 1, 10.0, 0.1, 9.0, 300),  # seed 0 not played: one ratio
]


def test_means_per_step_times_and_ratios_to_greedy_on_the_same_episodes() -> None:
    entries = {e["policy"]: e for e in inference_cost(ROWS)}
    assert list(entries) == ["greedy", "expert", "learned"]
    expert = entries["expert"]
    assert expert["episodes"] == 2 and expert["episode_seconds"] == 5.5 and expert["planning_seconds"] == 4.75
    assert expert["decision_ms_per_step"] == pytest.approx((2.0 + 2.0) / 2)  # 0.1 s / 50 and 0.2 s / 100
    assert expert["time_ratio"] == pytest.approx((3.0 / 1.0 + 8.0 / 2.0) / 2)  # per episode, then the mean
    assert expert["time_ratio_low"] < expert["time_ratio"] < expert["time_ratio_high"]
    assert entries["greedy"]["time_ratio"] == 1.0 and entries["greedy"]["decision_ms_per_step"] == 5.0
    learned = entries["learned"]
    assert learned["time_ratio"] == 5.0 and learned["ratio_episodes"] == 1 and math.isnan(learned["time_ratio_low"])
    text = inference_cost_markdown(list(entries.values()))
    assert "| expert | 2 | 5.500 | 4.750 | 2.000 | 3.50 [" in text
    assert "| learned | 1 | 10.000 | 0.100 | 30.000 | 5.00 |" in text


def test_without_greedy_there_is_no_ratio_column() -> None:
    entries = inference_cost([r for r in ROWS if r["policy"] != "greedy"])
    assert all(math.isnan(e["time_ratio"]) and e["ratio_episodes"] == 0 for e in entries)
    text = inference_cost_markdown(entries)
    assert "x greedy" not in text and "| expert | 2 | 5.500 | 4.750 | 2.000 |\n" in text


def test_a_row_without_steps_has_no_time_per_step() -> None:
    with pytest.raises(ValueError, match="row of greedy on m has no steps"):
        decision_ms_per_step(_row("greedy", 0, 1.0, 0.0, 0.0, 0))
    (entry,) = inference_cost([_row("greedy", 0, 1.0, 0.0, 0.0, 0)])
    assert math.isnan(entry["decision_ms_per_step"])


def test_an_episode_row_times_the_policys_act_calls() -> None:
    env = parallel_env(map=NON_SQUARE, n_robots=2, starts="spread", max_cycles=60)
    row = run_episode(make_policy("greedy"), env, seed=3)
    assert 0 < row["decision_seconds"] < row["episode_seconds"]
    (entry,) = summarize([row])
    assert entry["decision_ms_per_step"] == pytest.approx(1000 * row["decision_seconds"] / row["steps"])
    assert "| decision ms / step |" in summary_markdown([entry])


def test_evaluate_plays_every_policy_on_an_episode_before_the_next_and_returns_rows_policy_by_policy() -> None:
    from baselines.evaluation import evaluate_episodes

    played: list[tuple[str, int]] = []
    rows = evaluate_episodes(
        ["greedy", "random"],
        [(NON_SQUARE, 2, 0), (NON_SQUARE, 2, 1)],
        {"max_cycles": 5},
        on_row=lambda row: played.append((row["policy"], row["seed"])),
    )
    assert played == [("greedy", 0), ("random", 0), ("greedy", 1), ("random", 1)]
    assert [(r["policy"], r["seed"]) for r in rows] == [("greedy", 0), ("greedy", 1), ("random", 0), ("random", 1)]
