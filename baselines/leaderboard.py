"""The leaderboard of an evaluation: per map family and robot count, each policy's completion
rate, makespan (mean with a 95 % confidence interval) and makespan over the expert's.

The ratio is taken per episode (the policy's makespan over the reference policy's on the same
map, robots and seed) and then averaged, with its own 95 % t-interval. Makespans are those of
every episode, complete or not (a truncated episode counts its clock, so a policy that stalls
is not rewarded for stopping early); the completion column says how many finished.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

#: The policy whose makespan the ratio column divides by.
REFERENCE = "expert"
#: Confidence level of the intervals.
CONFIDENCE = 0.95
#: The ratio axis of ``leaderboard.png`` stops here (a random walk's 5x would flatten the rest).
RATIO_AXIS_MAX = 3.0


def mean_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """``(mean, low, high)``: the mean and its Student-t confidence interval.

    One value has no interval (``nan`` bounds); equal values have a zero-width one.
    """
    from scipy import stats

    n = len(values)
    if n == 0:
        return math.nan, math.nan, math.nan
    mean = math.fsum(values) / n
    if n == 1:
        return mean, math.nan, math.nan
    sem = float(stats.sem(values))
    if not math.isfinite(sem) or sem == 0.0:
        return mean, mean, mean
    low, high = stats.t.interval(confidence, n - 1, loc=mean, scale=sem)
    return mean, float(low), float(high)


def leaderboard(rows: Sequence[dict[str, Any]], reference: str = REFERENCE) -> list[dict[str, Any]]:
    """One entry per map x robots x policy (in first-seen order), then one ``map = "all"``,
    ``robots = 0`` entry per policy over all its episodes.

    Each entry: ``policy``, ``map``, ``robots``, ``episodes``, ``complete`` (fraction),
    ``makespan`` / ``makespan_low`` / ``makespan_high`` (mean and 95 % interval),
    ``ratio`` / ``ratio_low`` / ``ratio_high`` (mean per-episode makespan over the reference's)
    and ``ratio_episodes`` (episodes that had a reference episode with a positive makespan), and
    ``collisions``, the mean blocked moves per episode (``nan`` when the rows do not say).
    """
    base = {
        (r["map"], int(r["robots"]), int(r["seed"])): float(r["makespan"]) for r in rows if r["policy"] == reference
    }
    groups: dict[tuple[str, int, str], list[dict[str, Any]]] = {}
    overall: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["map"], int(row["robots"]), row["policy"]), []).append(row)
        overall.setdefault(row["policy"], []).append(row)

    def entry(policy: str, map_name: str, robots: int, group: list[dict[str, Any]]) -> dict[str, Any]:
        makespans = [float(r["makespan"]) for r in group]
        ratios = []
        for r in group:
            ref = base.get((r["map"], int(r["robots"]), int(r["seed"])))
            if ref is not None and math.isfinite(ref) and ref > 0:
                ratios.append(float(r["makespan"]) / ref)
        makespan, makespan_low, makespan_high = mean_interval(makespans)
        ratio, ratio_low, ratio_high = mean_interval(ratios)
        blocked = [float(r["collisions"]) for r in group if "collisions" in r]
        return {
            "policy": policy,
            "map": map_name,
            "robots": robots,
            "episodes": len(group),
            "complete": sum(float(r["coverage_rate"]) >= 1.0 for r in group) / len(group),
            "makespan": makespan,
            "makespan_low": makespan_low,
            "makespan_high": makespan_high,
            "ratio": ratio,
            "ratio_low": ratio_low,
            "ratio_high": ratio_high,
            "ratio_episodes": len(ratios),
            "collisions": math.fsum(blocked) / len(blocked) if blocked else math.nan,
        }

    entries = [entry(policy, m, n, group) for (m, n, policy), group in groups.items()]
    entries += [entry(policy, "all", 0, group) for policy, group in overall.items()]
    return entries


def _interval(mean: float, low: float, high: float, digits: int) -> str:
    if not math.isfinite(mean):
        return "–"
    if not (math.isfinite(low) and math.isfinite(high)):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def leaderboard_markdown(
    entries: Sequence[dict[str, Any]],
    title: str,
    reference: str = REFERENCE,
    reference_added: bool = False,
    families: dict[str, str] | None = None,
) -> str:
    """The leaderboard as Markdown: an overall table per policy, then one per family x robots.

    Args:
        entries: :func:`leaderboard` output.
        title: The heading (what was evaluated).
        reference: The ratio's reference policy.
        reference_added: The reference was not asked for and ran only to give the ratio.
        families: ``map -> family`` labels (e.g. :meth:`baselines.suites.Suite.families`).
    """
    families = families or {}

    def name(policy: str) -> str:
        return f"{policy} (reference)" if reference_added and policy == reference else policy

    lines = [
        f"# Leaderboard: {title}",
        "",
        f"Makespan: the slowest robot's time (t_s = 1, t_t = 1.5), mean over episodes with a "
        f"{100 * CONFIDENCE:.0f} % t-interval; every episode counts, complete or not. "
        f"x {reference}: per-episode makespan over the {reference}'s on the same map, robots and seed, "
        "mean and interval.",
    ]
    if reference_added:
        lines += [
            "",
            f"{reference} was not among the policies asked for: it ran as the reference of the ratio "
            "(its rows are in episodes.csv).",
        ]
    lines += [
        "",
        "## All episodes",
        "",
        f"| policy | episodes | complete % | x {reference} (mean [95 % CI]) | collisions / episode |",
        "|---|---:|---:|---:|---:|",
    ]
    for e in (e for e in entries if e["map"] == "all"):
        collisions = e.get("collisions", math.nan)
        lines.append(
            f"| {name(e['policy'])} | {e['episodes']} | {100 * e['complete']:.1f} | "
            f"{_interval(e['ratio'], e['ratio_low'], e['ratio_high'], 2)} | "
            f"{f'{collisions:.2f}' if math.isfinite(collisions) else '–'} |"
        )
    lines += [
        "",
        "## Per family and robot count",
        "",
        "| family | robots | policy | episodes | complete % | makespan (mean [95 % CI]) "
        f"| x {reference} (mean [95 % CI]) |",
        "|---|---:|---|---:|---:|---:|---:|",
    ]
    order = list(dict.fromkeys((e["map"], e["robots"]) for e in entries if e["map"] != "all"))
    for map_name, robots in order:
        label = families.get(map_name, "")
        family = f"{label} (`{map_name}`)" if label else f"`{map_name}`"
        for e in (e for e in entries if (e["map"], e["robots"]) == (map_name, robots)):
            lines.append(
                f"| {family} | {robots} | {name(e['policy'])} | {e['episodes']} | {100 * e['complete']:.0f} | "
                f"{_interval(e['makespan'], e['makespan_low'], e['makespan_high'], 1)} | "
                f"{_interval(e['ratio'], e['ratio_low'], e['ratio_high'], 2)} |"
            )
    return "\n".join(lines) + "\n"


def write_leaderboard_png(
    entries: Sequence[dict[str, Any]], path: str | Path, title: str, reference: str = REFERENCE
) -> Path:
    """Bars of makespan over the reference's (with the 95 % interval) and of completion, one
    group per family x robots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    groups = list(dict.fromkeys((e["map"], e["robots"]) for e in entries if e["map"] != "all"))
    policies = list(dict.fromkeys(e["policy"] for e in entries))
    lookup = {(e["map"], e["robots"], e["policy"]): e for e in entries}
    x = np.arange(len(groups))
    width = 0.8 / max(1, len(policies))
    finite = [e["ratio_high"] if math.isfinite(e["ratio_high"]) else e["ratio"] for e in entries]
    top = min(RATIO_AXIS_MAX, max([1.1, *(1.05 * v for v in finite if math.isfinite(v))]))
    fig, axes = plt.subplots(2, 1, figsize=(min(16.0, max(8.0, 0.25 * len(groups) * max(1, len(policies)) + 3)), 7.5))
    for k, policy in enumerate(policies):
        chosen = [lookup.get((m, r, policy)) for m, r in groups]
        ratio = np.array([e["ratio"] if e and math.isfinite(e["ratio"]) else 0.0 for e in chosen])
        low = np.array([e["ratio_low"] if e and math.isfinite(e["ratio_low"]) else v for e, v in zip(chosen, ratio)])
        high = np.array(
            [e["ratio_high"] if e and math.isfinite(e["ratio_high"]) else v for e, v in zip(chosen, ratio)]
        )
        offset = (k - (len(policies) - 1) / 2) * width
        axes[0].bar(x + offset, ratio, width, yerr=[ratio - low, high - ratio], label=policy, capsize=2)
        for position, value in zip(x + offset, ratio):
            if value > top:  # off the axis: print its value at the top
                axes[0].text(position, top, f"{value:.1f}", ha="center", va="top", fontsize=6, rotation=90)
        complete = [100 * e["complete"] if e else 0.0 for e in chosen]
        axes[1].bar(x + offset, complete, width, label=policy)
    labels = [f"{m.removeprefix('gen:')}\n{r} robots" for m, r in groups]
    axes[0].axhline(1.0, color="grey", lw=1, ls="--")
    axes[0].set_ylim(0, top)
    axes[0].set_ylabel(f"makespan / {reference}'s")
    axes[0].set_title(f"{title}: makespan over the {reference}'s (mean, 95 % CI; lower is better)", fontsize=9)
    axes[1].set_ylabel("complete episodes (%)")
    axes[1].set_ylim(0, 105)
    for ax in axes:
        ax.set_xticks(x, labels, fontsize=7)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=min(5, len(policies)))
    fig.tight_layout()
    target = Path(path)
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return target
