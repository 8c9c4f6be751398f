"""Writing evaluation results: ``episodes.csv``, ``summary.md`` and ``summary.png``."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.evaluation import ROW_KEYS


def write_episodes_csv(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """One line per episode, columns :data:`~baselines.evaluation.ROW_KEYS`."""
    target = Path(path)
    with target.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(ROW_KEYS))
        writer.writeheader()
        for row in rows:
            writer.writerow({key: row[key] for key in ROW_KEYS})
    return target


def _fmt(value: float, digits: int = 1) -> str:
    return "inf" if not math.isfinite(value) else f"{value:.{digits}f}"


def summary_markdown(summary: Sequence[dict[str, Any]]) -> str:
    """The paper's Table 3 (time of the slowest/fastest/average robot and their Ratio) per
    policy x map x robots, and Table 4 (coverage rate), as Markdown."""
    lines = [
        "## Time (t_s = 1, t_t = 1.5): mean ± std over episodes",
        "",
        "| map | robots | policy | episodes | Max (makespan) | Min | Ave | Ratio | turns | collisions |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for e in sorted(summary, key=lambda e: (e["map"], e["robots"])):
        lines.append(
            f"| {e['map']} | {e['robots']} | {e['policy']} | {e['episodes']} | "
            f"{_fmt(e['makespan'])} ± {_fmt(e['makespan_std'])} | {_fmt(e['min_time'])} | "
            f"{_fmt(e['mean_time'])} | {_fmt(e['time_ratio'], 2)} | {_fmt(e['turns'], 0)} | "
            f"{_fmt(e['collisions'], 1)} |"
        )
    lines += [
        "",
        "## Coverage of reachable free cells",
        "",
        "| map | robots | policy | coverage rate | complete episodes | planning s | episode s |",
        "|---|---:|---|---:|---:|---:|---:|",
    ]
    for e in sorted(summary, key=lambda e: (e["map"], e["robots"])):
        lines.append(
            f"| {e['map']} | {e['robots']} | {e['policy']} | {100 * e['coverage_rate']:.2f} % | "
            f"{100 * e['complete']:.0f} % | {e['planning_seconds']:.3f} | {e['episode_seconds']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def write_summary_png(summary: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Bar charts of makespan and coverage per policy, one group per map x robots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    groups = sorted({(e["map"], e["robots"]) for e in summary})
    policies = list(dict.fromkeys(e["policy"] for e in summary))
    lookup = {(e["map"], e["robots"], e["policy"]): e for e in summary}
    x = np.arange(len(groups))
    width = 0.8 / max(1, len(policies))
    fig, axes = plt.subplots(1, 2, figsize=(max(8, 2.2 * len(groups) + 4), 4.2))
    for k, policy in enumerate(policies):
        entries = [lookup.get((m, r, policy)) for m, r in groups]
        makespan = [e["makespan"] if e and math.isfinite(e["makespan"]) else 0.0 for e in entries]
        spread = [e["makespan_std"] if e else 0.0 for e in entries]
        coverage = [100 * e["coverage_rate"] if e else 0.0 for e in entries]
        offset = (k - (len(policies) - 1) / 2) * width
        bars = axes[0].bar(x + offset, makespan, width, yerr=spread, label=policy, capsize=2)
        for bar, entry in zip(bars, entries):
            if entry and entry["complete"] < 1.0:  # a makespan of an unfinished coverage
                bar.set_hatch("//")
                bar.set_alpha(0.55)
        axes[1].bar(x + offset, coverage, width, label=policy)
    labels = [f"{m}\n{r} robots" for m, r in groups]
    for ax, title, ylabel in (
        (axes[0], "Makespan (lower is better; hatched: coverage < 100 %)", "max_i T_i"),
        (axes[1], "Coverage of reachable cells", "%"),
    ):
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.grid(axis="y", alpha=0.3)
    axes[1].set_ylim(0, 105)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    target = Path(path)
    fig.savefig(target, dpi=110)
    plt.close(fig)
    return target
