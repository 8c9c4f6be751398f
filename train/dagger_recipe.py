"""The shipped DAgger recipes (``coverage-envs train dagger``): their defaults per map size, the
observation keywords of a run and the record files (``recipe.md``, ``recipe.json``) of a
finished one.

``--size 16`` rebuilds the shipped ``learned`` (``docs/training/dagger-corridor-relative/``): the
``greedy-corridor`` teacher, the recipe's channels plus ``work_relative``, the four 16 x 16
families, 2-4 robots, 240 teacher-driven episodes (4 epochs), then 8 DAgger rounds of 64
student-driven episodes (2 epochs each) within 30 CPU minutes. ``--size 32`` rebuilds
``learned-32`` (``docs/training/dagger-32-relative/``): the ``greedy-sweep`` teacher with
``work_relative``, the families of :data:`RECIPE_FAMILIES_32`, 4 robots, 84 teacher-driven
episodes (6 epochs), then 5 DAgger rounds of 28 episodes (2 epochs each) within 50 CPU minutes.
The round counts are those the shipped runs played: the budget stopped the 16 x 16 run after 8
rounds and the 32 x 32 one was stopped by hand after 5, so with these counts the number of rounds
does not depend on the machine's speed as long as the budget lets them all run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from train.dagger import CHANNELS, FAMILIES_16, FAMILIES_32, DaggerConfig
from train.teachers import teacher_channels

#: The families of the 32 x 32 recipe: :data:`train.dagger.FAMILIES_32` with the corridor mazes
#: twice (the shipped ``learned-32``'s families).
RECIPE_FAMILIES_32: tuple[str, ...] = (*FAMILIES_32, "maze-32-32-2")

#: Per map size: the families, robot counts and the defaults of the size-dependent options (the
#: flags of the shipped ``learned`` and ``learned-32``).
SIZES: dict[int, dict[str, Any]] = {
    16: {
        "families": FAMILIES_16,
        "robots": (2, 3, 4),
        "defaults": {"minutes": 30.0, "episodes": 240, "dagger_rounds": 8, "dagger_episodes": 64, "epochs": 4,
                     "dagger_epochs": 2, "init_from": None, "teacher": "greedy-corridor", "work_relative": True,
                     "budget_clock": "cpu"},
    },
    32: {
        "families": RECIPE_FAMILIES_32,
        "robots": (4,),
        "defaults": {"minutes": 50.0, "episodes": 84, "dagger_rounds": 5, "dagger_episodes": 28, "epochs": 6,
                     "dagger_epochs": 2, "init_from": None, "teacher": "greedy-sweep", "work_relative": True,
                     "budget_clock": "cpu"},
    },
}  # fmt: skip

#: The shipped model each size's defaults rebuild (its record folder under ``docs/training/``).
SHIPPED_RECORDS: dict[int, str] = {16: "dagger-corridor-relative", 32: "dagger-32-relative"}


def observation_keywords(
    teachers: list[str],
    *,
    channels: bool = True,
    work_relative: bool = False,
    teammates_ahead: bool = False,
    view_radius: int | None = None,
) -> dict[str, Any]:
    """The observation keywords of a run: the recipe's channels and those the ``teachers`` need
    (``channels=False``: none of them, the default observation), plus the optional ones."""
    observation: dict[str, Any] = {}
    if channels:
        observation.update(CHANNELS)
        for teacher in teachers:
            observation.update(teacher_channels(teacher))
    if work_relative:
        observation["work_relative"] = True
    if teammates_ahead:
        observation["teammates_ahead"] = True
    if view_radius is not None:
        observation["view_radius"] = view_radius
    return observation


def recipe_lines(config: DaggerConfig, result: dict[str, Any], size: int, channels: bool) -> list[str]:
    """The Markdown of ``recipe.md``: the run's settings and one table row per round."""
    rows = result["rows"]
    last, clock = rows[-1], config.budget_clock
    dagger_rounds = len(rows) - 1 - sum(int(row.get("final", 0)) for row in rows)
    lines = [
        f"# DAgger recipe ({size} x {size}): {config.teacher} teacher, "
        f"{'channels on' if channels else 'default observation'}",
        "",
        f"- families {', '.join(config.families)}; robots {', '.join(map(str, config.robot_counts))}; "
        f"observation keywords {config.observation or 'none (defaults)'}",
        *(
            [f"- maps sensed as the robots go, sensing radius {', '.join(map(str, config.sensing_radii))} "
             "(a shared known map)"]
            if config.sensing_radii
            else []
        ),
        f"- actor initialised from {config.init_from}" if config.init_from else "- a fresh actor",
        f"- {dagger_rounds} DAgger rounds after {config.episodes} teacher episodes; {result['samples']:,} robot-steps; "
        f"final teacher-action accuracy {100 * last['accuracy']:.1f} %",
        *([_second_teacher_line(config, result)] if config.second_teacher else []),
        f"- {result['minutes']:.1f} {clock}-clock min (budget {config.max_minutes} {clock} min), "
        f"{result['wall_minutes']:.1f} min of wall-clock (data, fitting and the per-round curve episodes)",
        "",
        f"| round | {clock} minutes | wall minutes | robot-steps | driver coverage % | accuracy % | "
        "curve complete % | curve x greedy |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {int(row['round'])} | {row['minutes_with_curve']:.1f} | {row['wall_minutes_with_curve']:.1f} | "
            f"{int(row['samples']):,} | "
            f"{100 * row['driver_coverage']:.1f} | {100 * row['accuracy']:.1f} | "
            f"{100 * row.get('curve_complete', float('nan')):.0f} | {row.get('curve_over_greedy', float('nan')):.2f} |"
        )
    return [*lines, "", "![learning curve](learning_curve.png)", ""]


def _second_teacher_line(config: DaggerConfig, result: dict[str, Any]) -> str:
    return (
        f"- second teacher {config.second_teacher}"
        + (f" {config.second_options}" if config.second_options else "")
        + f": {result['second_samples']:,} robot-steps it labelled in "
        + (f"the first {config.second_steps} team steps of " if config.second_steps else "")
        + f"{config.second_driver}-driven episodes of a second process, weight {config.second_weight}; "
        + (
            f"a final fit of {config.final_n_epochs} epochs on all the data (the last row)"
            if config.final_n_epochs
            else "no final fit"
        )
    )


def write_record(
    config: DaggerConfig, result: dict[str, Any], arguments: dict[str, Any], size: int, channels: bool
) -> str:
    """Write ``OUT/recipe.md`` and ``OUT/recipe.json`` (``arguments``: the run's options by name,
    the progress rows, the minutes on the budget clock and the wall clock); return the Markdown."""
    text = "\n".join(recipe_lines(config, result, size, channels))
    Path(config.out, "recipe.md").write_text(text)
    record = {
        "args": arguments,
        "budget_clock": config.budget_clock,
        "minutes": result["minutes"],
        "wall_minutes": result["wall_minutes"],
        "samples": result["samples"],
        "second_samples": result["second_samples"],
        "progress": result["rows"],
    }
    Path(config.out, "recipe.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    return text
