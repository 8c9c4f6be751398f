"""Named evaluation suites: fixed episodes on maps that no training default draws.

A suite is a fixed list of episodes, each ``(map, robots, seed)``: map families (the generator
specs of :func:`coverage_envs.generator_from_spec`, a new map per seed) and bundled maps (new
spread starts per seed) x robot counts x episode seeds. ``coverage-envs evaluate --suite NAME``
plays every policy on all of them.

Seeds come from reserved ranges (:mod:`baselines.seeds`): :data:`HELDOUT_SEEDS` for the held-out
suites that results are quoted on, :data:`VALIDATION_SEEDS` for the ``validation-*`` suites that
recipes are chosen on.
Both ranges are disjoint from every seed the training defaults use (``train/``: the vector env's
episode streams, behaviour-cloning data and the periodic evaluation; tested in
``tests/baselines/test_suites.py``). An episode seed fixes the map (generators) and the starts, so a suite
gives the same episodes on every run.

The ``*-online-*`` suites play the same families on maps the robots sense as they go
(docs/online.md): each family twice, as ``sensed-2:MAP`` and ``sensed-4:MAP`` (sensing radius 2
and 4, the same episodes), from their own part of the reserved ranges: :data:`HELDOUT_ONLINE_SEEDS`
and :data:`VALIDATION_ONLINE_SEEDS`.
"""

from __future__ import annotations

from dataclasses import dataclass

from baselines.evaluation import sensed_entry, split_sensed
from baselines.seeds import (
    HELDOUT_ONLINE_SEEDS,
    HELDOUT_SEEDS,
    ONLINE_32_OFFSET,
    VALIDATION_ONLINE_SEEDS,
    VALIDATION_SEEDS,
)

#: the suites' seed ranges (baselines.seeds), named here too
__all__ = ["HELDOUT_ONLINE_SEEDS", "HELDOUT_SEEDS", "VALIDATION_ONLINE_SEEDS", "VALIDATION_SEEDS"]

#: Map families of the 16 x 16 suites: ``(family, map)``, ``map`` a ``gen:SPEC`` or bundled name.
FAMILIES_16 = (
    ("single-cell obstacles 10 %", "gen:random-16-16-10"),
    ("rectangles 12 %", "gen:blobs-16-16-12"),
    ("rooms with doors (side 5)", "gen:rooms-16-16-5"),
    ("corridor maze (width 2)", "gen:maze-16-16-2"),
)
#: Map families of the 32 x 32 suites, then the bundled 32 x 32 maps (MovingAI benchmarks and
#: the paper's maps d and e; new spread starts per seed).
FAMILIES_32 = (
    ("single-cell obstacles 10 %", "gen:random-32-32-10"),
    ("rectangles 12 %", "gen:blobs-32-32-12"),
    ("rooms with doors (side 7)", "gen:rooms-32-32-7"),
    ("corridor maze (width 2)", "gen:maze-32-32-2"),
    ("bundled: random-32-32-20", "random-32-32-20"),
    ("bundled: room-32-32-4", "room-32-32-4"),
    ("bundled: maze-32-32-2", "maze-32-32-2"),
    ("bundled: paper-d", "paper-d"),
    ("bundled: paper-e", "paper-e"),
)

#: Map families of the 64 x 64 suites, then the bundled 64 x 64 benchmark maps.
FAMILIES_64 = (
    ("single-cell obstacles 10 %", "gen:random-64-64-10"),
    ("rectangles 12 %", "gen:blobs-64-64-12"),
    ("rooms with doors (side 9)", "gen:rooms-64-64-9"),
    ("corridor maze (width 2)", "gen:maze-64-64-2"),
    ("bundled: random-64-64-10", "random-64-64-10"),
    ("bundled: room-64-64-8", "room-64-64-8"),
)
#: The map families of the mixed suites at 48 x 48 (between the 32 and 64 x 64 families).
FAMILIES_48 = (
    ("single-cell obstacles 10 %", "gen:random-48-48-10"),
    ("rectangles 12 %", "gen:blobs-48-48-12"),
    ("rooms with doors (side 7)", "gen:rooms-48-48-7"),
    ("corridor maze (width 2)", "gen:maze-48-48-2"),
)
#: The paper's five maps (Huang, Li and Zhao: a-c 64 x 64, d and e 32 x 32).
PAPER_MAPS = tuple((f"bundled: paper-{name}", f"paper-{name}") for name in "abcde")
#: The mixed suites' sizes: ``(families, robot counts)``, every size 16 to 64 and team 2 to 16.
MIXED = (
    (FAMILIES_16, (2, 4)),
    (FAMILIES_32[:4], (4, 8)),
    (FAMILIES_48, (4, 8, 16)),
    (FAMILIES_64[:4], (8, 16)),
)


@dataclass(frozen=True)
class SuiteEntry:
    """One map family (or bundled map) of a suite, with its robot counts and episode seeds."""

    family: str
    map: str
    robots: tuple[int, ...]
    seeds: range

    @property
    def sensing_radius(self) -> int | None:
        """The sensing radius of a ``sensed-R:MAP`` entry (``None``: the map is known)."""
        return split_sensed(self.map)[0]

    @property
    def base_map(self) -> str:
        """The map without a ``sensed-R:`` prefix (a ``gen:SPEC`` or a bundled name)."""
        return split_sensed(self.map)[1]


@dataclass(frozen=True)
class Suite:
    """A named, fixed list of evaluation episodes."""

    name: str
    description: str
    entries: tuple[SuiteEntry, ...]

    def episodes(self) -> list[tuple[str, int, int]]:
        """Every ``(map, robots, seed)`` of the suite, in a fixed order."""
        return [(e.map, n, seed) for e in self.entries for n in e.robots for seed in e.seeds]

    def row_episodes(self, per_row: int = 1) -> list[tuple[str, int, int]]:
        """The first ``per_row`` episodes of every map x robot-count row, in :meth:`episodes`' order."""
        return [(e.map, n, seed) for e in self.entries for n in e.robots for seed in e.seeds[:per_row]]

    def families(self) -> dict[str, str]:
        """``map -> family`` label (the map column of the results is the map spec)."""
        return {e.map: e.family for e in self.entries}

    def seed_span(self) -> range:
        """The smallest range holding every seed of the suite."""
        low = min(e.seeds.start for e in self.entries)
        high = max(e.seeds.stop for e in self.entries)
        return range(low, high)


#: Sensing radii of the online suites.
ONLINE_SENSING_RADII = (2, 4)


def _suite(
    name: str,
    description: str,
    families: tuple[tuple[str, str], ...],
    robots: tuple[int, ...],
    first_seed: int,
    episodes: int,
) -> Suite:
    seeds = range(first_seed, first_seed + episodes)
    return Suite(name, description, tuple(SuiteEntry(family, spec, robots, seeds) for family, spec in families))


def _mixed_suite(name: str, description: str, first_seed: int, episodes: int) -> Suite:
    """Every size of :data:`MIXED` with its robot counts in one suite, on the same seeds."""
    seeds = range(first_seed, first_seed + episodes)
    entries = tuple(
        SuiteEntry(f"{family}, {spec.split('-')[1]} x {spec.split('-')[2]}", spec, robots, seeds)
        for families, robots in MIXED
        for family, spec in families
    )
    return Suite(name, description, entries)


def sensed_families(families: tuple[tuple[str, str], ...]) -> tuple[tuple[str, str], ...]:
    """Each family at each of :data:`ONLINE_SENSING_RADII`: ``(family, sensing radius R)``,
    ``sensed-R:MAP`` (the map entry of :func:`baselines.evaluation.episode_env`)."""
    return tuple(
        (f"{family}, sensing radius {radius}", sensed_entry(spec, radius))
        for family, spec in families
        for radius in ONLINE_SENSING_RADII
    )


#: Episodes per family x robot count.
EPISODES_16 = 8
EPISODES_32 = 8
#: Episodes per family x robot count of ``validation-16-large`` (its first 8 are validation-16's).
EPISODES_16_LARGE = 32
#: Episodes per family x robot count of the 64 x 64, mixed and paper-map suites.
EPISODES_64 = 4
#: Where the 64 x 64, mixed and paper-map suites start in the held-out and validation ranges
#: (past the 16, 32 and online suites, before the DAgger curve seeds).
OFFSET_64, OFFSET_MIXED, OFFSET_PAPER = 400_000, 420_000, 440_000

SUITES: dict[str, Suite] = {
    suite.name: suite
    for suite in (
        _suite(
            "heldout-16",
            "16 x 16, four map families, 2, 3 and 4 robots",
            FAMILIES_16,
            (2, 3, 4),
            HELDOUT_SEEDS.start,
            EPISODES_16,
        ),
        _suite(
            "heldout-32",
            "32 x 32, four map families and five bundled maps, 4 robots",
            FAMILIES_32,
            (4,),
            HELDOUT_SEEDS.start + 100_000,
            EPISODES_32,
        ),
        _suite(
            "validation-16",
            "as heldout-16 on validation seeds (choose recipes here)",
            FAMILIES_16,
            (2, 3, 4),
            VALIDATION_SEEDS.start,
            EPISODES_16,
        ),
        _suite(
            "validation-16-large",
            "validation-16 and 24 more episodes of each row (32): paired differences with half the noise",
            FAMILIES_16,
            (2, 3, 4),
            VALIDATION_SEEDS.start,
            EPISODES_16_LARGE,
        ),
        _suite(
            "validation-32",
            "as heldout-32 on validation seeds (choose recipes here)",
            FAMILIES_32,
            (4,),
            VALIDATION_SEEDS.start + 100_000,
            EPISODES_32,
        ),
        _suite(
            "heldout-64",
            "64 x 64, four map families and two bundled maps, 4, 8 and 16 robots",
            FAMILIES_64,
            (4, 8, 16),
            HELDOUT_SEEDS.start + OFFSET_64,
            EPISODES_64,
        ),
        _suite(
            "validation-64",
            "as heldout-64 on validation seeds (choose recipes here)",
            FAMILIES_64,
            (4, 8, 16),
            VALIDATION_SEEDS.start + OFFSET_64,
            EPISODES_64,
        ),
        _mixed_suite(
            "heldout-mixed",
            "every size 16 to 64 (four families each) and team size 2 to 16 in one suite",
            HELDOUT_SEEDS.start + OFFSET_MIXED,
            EPISODES_64,
        ),
        _mixed_suite(
            "validation-mixed",
            "as heldout-mixed on validation seeds (choose recipes here)",
            VALIDATION_SEEDS.start + OFFSET_MIXED,
            EPISODES_64,
        ),
        _suite(
            "heldout-paper",
            "the paper's maps a-e (bundled; new spread starts per seed), 2, 4 and 8 robots",
            PAPER_MAPS,
            (2, 4, 8),
            HELDOUT_SEEDS.start + OFFSET_PAPER,
            EPISODES_64,
        ),
        _suite(
            "validation-paper",
            "as heldout-paper on validation seeds (choose recipes here)",
            PAPER_MAPS,
            (2, 4, 8),
            VALIDATION_SEEDS.start + OFFSET_PAPER,
            EPISODES_64,
        ),
        _suite(
            "heldout-online-16",
            "16 x 16, four map families sensed with radius 2 and 4, 3 robots",
            sensed_families(FAMILIES_16),
            (3,),
            HELDOUT_ONLINE_SEEDS.start,
            EPISODES_16,
        ),
        _suite(
            "heldout-online-32",
            "32 x 32, four map families and five bundled maps sensed with radius 2 and 4, 4 robots",
            sensed_families(FAMILIES_32),
            (4,),
            HELDOUT_ONLINE_SEEDS.start + ONLINE_32_OFFSET,
            EPISODES_32,
        ),
        _suite(
            "validation-online-16",
            "as heldout-online-16 on validation seeds (choose recipes here)",
            sensed_families(FAMILIES_16),
            (3,),
            VALIDATION_ONLINE_SEEDS.start,
            EPISODES_16,
        ),
        _suite(
            "validation-online-32",
            "as heldout-online-32 on validation seeds (choose recipes here)",
            sensed_families(FAMILIES_32),
            (4,),
            VALIDATION_ONLINE_SEEDS.start + ONLINE_32_OFFSET,
            EPISODES_32,
        ),
    )
}


def get_suite(name: str) -> Suite:
    """The suite called ``name`` (a clear error naming the known suites otherwise)."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r} for --suite; suites: {', '.join(SUITES)}")
    return SUITES[name]
