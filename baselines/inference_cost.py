"""What each policy of an evaluation costs to run: episode, planning and per-step decision times.

From the rows of :func:`baselines.evaluate` (``episodes.csv``), one entry per policy over all
its episodes: the mean wall-clock seconds of an episode (reset to the last step, planning
included), of its planning (a planner's plan at reset and its replans; near 0 for a reactive
policy), the mean decision time per team step (all of the policy's ``act`` calls of an episode
over its steps, in milliseconds) and, when the reference policy (``greedy``) ran on the same
episodes, the mean per-episode ratio of the policy's episode time to the reference's on the
same map, robots and seed, with its 95 % t-interval. All of it is measured in the one run, so the
ratio compares policies under the same machine load.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from baselines.evaluation import decision_ms_per_step
from baselines.leaderboard import CONFIDENCE, mean_interval

#: The policy whose episode time the ratio divides by.
COST_REFERENCE = "greedy"


def inference_cost(rows: Sequence[dict[str, Any]], reference: str = COST_REFERENCE) -> list[dict[str, Any]]:
    """One entry per policy (in first-seen order) of its episodes in ``rows``.

    Each entry: ``policy``, ``episodes``, ``episode_seconds``, ``planning_seconds`` (means),
    ``decision_ms_per_step`` (mean over the episodes with a step), and ``time_ratio`` /
    ``time_ratio_low`` / ``time_ratio_high`` (mean per-episode episode time over the
    ``reference``'s, with its interval; ``nan`` without reference episodes) with
    ``ratio_episodes``, the episodes that had a reference episode.
    """
    base = {
        (r["map"], int(r["robots"]), int(r["seed"])): float(r["episode_seconds"])
        for r in rows
        if r["policy"] == reference
    }
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(str(row["policy"]), []).append(row)
    entries = []
    for policy, group in groups.items():
        ratios = []
        for r in group:
            ref = base.get((r["map"], int(r["robots"]), int(r["seed"])))
            if ref is not None and ref > 0:
                ratios.append(float(r["episode_seconds"]) / ref)
        per_step = [decision_ms_per_step(r) for r in group if int(r["steps"]) > 0]
        ratio, low, high = mean_interval(ratios)
        entries.append(
            {
                "policy": policy,
                "episodes": len(group),
                "episode_seconds": math.fsum(float(r["episode_seconds"]) for r in group) / len(group),
                "planning_seconds": math.fsum(float(r["planning_seconds"]) for r in group) / len(group),
                "decision_ms_per_step": math.fsum(per_step) / len(per_step) if per_step else math.nan,
                "time_ratio": ratio,
                "time_ratio_low": low,
                "time_ratio_high": high,
                "ratio_episodes": len(ratios),
            }
        )
    return entries


def _number(value: float, digits: int) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else "–"


def inference_cost_markdown(entries: Sequence[dict[str, Any]], reference: str = COST_REFERENCE) -> str:
    """The :func:`inference_cost` entries as a Markdown section (the ratio column only when the
    reference ran)."""
    with_ratio = any(e["ratio_episodes"] for e in entries)
    lines = [
        "## Inference cost per policy: mean over its episodes",
        "",
        "Wall-clock times of this run: an episode from reset to its last step (planning included), "
        "its planning (a planner's plan and replans), and the decision time per team step (all of "
        "the policy's act calls over the episode's steps).",
    ]
    if with_ratio:
        lines[-1] += (
            f" x {reference}: per-episode episode time over the {reference}'s on the same map, robots and "
            f"seed, mean [{100 * CONFIDENCE:.0f} % CI]."
        )
    header = "| policy | episodes | episode s | planning s | decision ms / step |"
    rule = "|---|---:|---:|---:|---:|"
    if with_ratio:
        header += f" episode time x {reference} |"
        rule += "---:|"
    lines += ["", header, rule]
    for e in entries:
        line = (
            f"| {e['policy']} | {e['episodes']} | {_number(e['episode_seconds'], 3)} | "
            f"{_number(e['planning_seconds'], 3)} | {_number(e['decision_ms_per_step'], 3)} |"
        )
        if with_ratio:
            ratio, low, high = e["time_ratio"], e["time_ratio_low"], e["time_ratio_high"]
            text = _number(ratio, 2)
            if math.isfinite(low) and math.isfinite(high):
                text += f" [{low:.2f}, {high:.2f}]"
            line += f" {text} |"
        lines.append(line)
    return "\n".join(lines) + "\n"
