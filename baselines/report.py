"""Writing evaluation results: ``episodes.csv``, ``summary.md`` and ``summary.png``."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from baselines.evaluation import ROW_KEYS
from baselines.leaderboard import REFERENCE, leaderboard, write_leaderboard_png

_INT_KEYS = frozenset(
    ("robots", "seed", "turns", "moves", "collisions", "steps", "covered_cells", "reachable_cells", "unreachable_cells")
)
_BOOL_KEYS = frozenset(("terminated", "truncated"))
_TEXT_KEYS = frozenset(("policy", "map", "breakdowns"))


def write_episodes_csv(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """One line per episode, columns :data:`~baselines.evaluation.ROW_KEYS`."""
    with EpisodeLog(path, append=False) as log:
        for row in rows:
            log.append(row)
    return log.path


class EpisodeLog:
    """``episodes.csv`` written one row at a time, flushed after each, so an interrupted run
    keeps every finished episode. With ``append`` an existing file of the same columns is
    continued (the header is written only to a new or empty file)."""

    def __init__(self, path: str | Path, append: bool = False) -> None:
        self.path = Path(path)
        existing = append and self.path.is_file() and self.path.stat().st_size > 0
        if existing:
            with self.path.open(newline="") as handle:
                header = next(csv.reader(handle), [])
            if header != list(ROW_KEYS):
                raise ValueError(
                    f"{self.path} has other columns than this version writes; use --overwrite to start it anew"
                )
        self._handle = self.path.open("a" if existing else "w", newline="")
        self._writer = csv.DictWriter(self._handle, fieldnames=list(ROW_KEYS))
        if not existing:
            self._writer.writeheader()
            self._handle.flush()
        self.written = 0

    def append(self, row: dict[str, Any]) -> None:
        """Write one row and flush it to the file."""
        self._writer.writerow({key: row[key] for key in ROW_KEYS})
        self._handle.flush()
        self.written += 1

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> EpisodeLog:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()


def _typed(key: str, text: str) -> Any:
    if key in _TEXT_KEYS:
        return text
    if key in _BOOL_KEYS:
        return text == "True"
    if key in _INT_KEYS:
        return int(text)
    return float(text)


def read_episodes_csv(path: str | Path) -> list[dict[str, Any]]:
    """The rows of an ``episodes.csv`` with their types (as :func:`~baselines.evaluate` returns
    them). A row cut short by an interruption (the last line) is left out."""
    rows: list[dict[str, Any]] = []
    with Path(path).open(newline="") as handle:
        for line, record in enumerate(csv.DictReader(handle), start=2):
            if any(record.get(key) in (None, "") for key in ROW_KEYS):
                continue
            try:
                rows.append({key: _typed(key, record[key]) for key in ROW_KEYS})
            except ValueError:
                raise ValueError(f"{path}, line {line}: not an episodes.csv row") from None
    return rows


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
        "| map | robots | policy | coverage rate | complete episodes | planning s | episode s | decision ms / step |",
        "|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    for e in sorted(summary, key=lambda e: (e["map"], e["robots"])):
        lines.append(
            f"| {e['map']} | {e['robots']} | {e['policy']} | {100 * e['coverage_rate']:.2f} % | "
            f"{100 * e['complete']:.0f} % | {e['planning_seconds']:.3f} | {e['episode_seconds']:.2f} | "
            f"{_fmt(e.get('decision_ms_per_step', math.nan), 3)} |"
        )
    unreachable: dict[tuple[str, int], float] = {}
    for e in summary:  # the same maps and starts for every policy: one line per map x robots
        if e.get("unreachable_cells", 0) > 0:
            key = (e["map"], e["robots"])
            unreachable[key] = max(unreachable.get(key, 0.0), e["unreachable_cells"])
    if unreachable:
        lines.append("")
    for (map_name, robots), cells in sorted(unreachable.items()):
        lines.append(
            f"- {map_name}, {robots} robots: {_fmt(cells, 0)} free cells (mean per episode) are unreachable "
            "from the starts; coverage counts the reachable cells only"
        )
    return "\n".join(lines) + "\n"


def write_summary_png(
    summary: Sequence[dict[str, Any]],
    path: str | Path,
    rows: Sequence[dict[str, Any]] | None = None,
    reference: str = REFERENCE,
) -> Path:
    """The evaluation's picture, one group of bars per map x robots.

    With the episode ``rows`` and the ``reference`` policy among them: makespan over the
    reference's, per episode (mean and 95 % interval), and complete episodes beside it, as
    :func:`~baselines.leaderboard.write_leaderboard_png` draws them, so a random walk's long
    makespans do not squeeze the others. Otherwise the mean makespans themselves (hatched where a
    coverage was not complete) and the coverage.
    """
    if rows and any(r["policy"] == reference for r in rows):
        return write_leaderboard_png(leaderboard(rows, reference), path, "Evaluation", reference)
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
        (axes[0], "Makespan (lower is better; hatched: coverage < 100 %)", "time of the slowest robot (moves + turns)"),
        (axes[1], "Coverage of reachable cells", "covered (%)"),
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
