"""Evaluation suites: fixed episodes, reserved seed ranges disjoint from every training default."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.evaluation import TIMING_KEYS, evaluate_episodes
from baselines.suites import HELDOUT_SEEDS, SUITES, VALIDATION_SEEDS, get_suite
from coverage_envs.map_generators import generator_from_spec
from coverage_envs.map_io import load_map

ROOT = Path(__file__).resolve().parents[2]


def _overlap(a: range, b: range) -> bool:
    return max(a.start, b.start) < min(a.stop, b.stop)


def test_reserved_ranges_are_disjoint_and_hold_their_suites() -> None:
    assert not _overlap(HELDOUT_SEEDS, VALIDATION_SEEDS)
    for suite in SUITES.values():
        reserved = HELDOUT_SEEDS if suite.name.startswith("heldout") else VALIDATION_SEEDS
        span = suite.seed_span()
        assert reserved.start <= span.start and span.stop <= reserved.stop, suite.name
    assert {"heldout-16", "heldout-32", "validation-16", "validation-32"} <= set(SUITES)


def test_suites_cover_the_families_sizes_and_robot_counts_of_the_protocol() -> None:
    for name, size, robots in (("heldout-16", 16, {2, 3, 4}), ("heldout-32", 32, {4})):
        suite = get_suite(name)
        kinds = {e.map.removeprefix("gen:").split("-")[0] for e in suite.entries if e.map.startswith("gen:")}
        assert {"random", "blobs", "rooms", "maze"} <= kinds
        for entry in suite.entries:
            grid = load_map(entry.map) if not entry.map.startswith("gen:") else None
            spec_size = grid.shape if grid is not None else tuple(map(int, entry.map.split("-")[1:3]))
            assert spec_size == (size, size), entry
            assert set(entry.robots) == robots
    held, valid = get_suite("heldout-16"), get_suite("validation-16")
    assert [e.map for e in held.entries] == [e.map for e in valid.entries]
    large = get_suite("validation-16-large")  # validation-16's episodes first in every row, 4 x as many
    assert len(large.episodes()) == 4 * len(valid.episodes())
    assert set(valid.episodes()) <= set(large.episodes()) and large.row_episodes(8) == valid.episodes()
    curve_seeds = importlib.import_module("train.dagger").CURVE_SEEDS if importlib.util.find_spec("torch") else None
    assert curve_seeds is None or curve_seeds not in large.seed_span()
    with pytest.raises(ValueError, match="unknown suite 'nope' for --suite"):
        get_suite("nope")


@pytest.mark.parametrize("name", sorted(SUITES))
def test_every_suite_map_is_generated_the_same_way_twice(name: str) -> None:
    for entry in get_suite(name).entries:
        if not entry.base_map.startswith("gen:"):
            load_map(entry.base_map)
            continue
        make = generator_from_spec(entry.base_map.removeprefix("gen:"))
        for seed in entry.seeds:
            first = make(np.random.default_rng(seed)).obstacles
            assert np.array_equal(first, make(np.random.default_rng(seed)).obstacles)


def test_online_suites_sense_each_family_at_radius_2_and_4_on_their_own_seeds() -> None:
    known_map_seeds = [get_suite(name).seed_span() for name in SUITES if "online" not in name]
    for size, robots in ((16, (3,)), (32, (4,))):
        held, valid = get_suite(f"heldout-online-{size}"), get_suite(f"validation-online-{size}")
        plain = get_suite(f"heldout-{size}")
        for suite in (held, valid):
            radii = {e.sensing_radius for e in suite.entries}
            assert radii == {2, 4}
            # Every family of the known-map suite, at both radii, on the same episodes.
            assert {(e.base_map, e.sensing_radius) for e in suite.entries} == {
                (e.map, r) for e in plain.entries for r in (2, 4)
            }
            assert len({e.seeds for e in suite.entries}) == 1 and all(e.robots == robots for e in suite.entries)
            assert not any(_overlap(suite.seed_span(), span) for span in known_map_seeds)
        assert [e.map for e in held.entries] == [e.map for e in valid.entries]
    row = evaluate_episodes(["greedy"], [get_suite("heldout-online-16").episodes()[0]])[0]
    assert row["map"].startswith("sensed-2:gen:") and row["coverage_rate"] == 1.0


def test_a_suite_gives_the_same_episodes_on_two_runs() -> None:
    suite = get_suite("heldout-16")
    episodes = suite.episodes()
    assert episodes == get_suite("heldout-16").episodes() and len(set(episodes)) == len(episodes)
    # The first episode of every family and robot count, played twice.
    sample = list({(m, n): (m, n, seed) for m, n, seed in reversed(episodes)}.values())
    runs = [evaluate_episodes(["greedy"], sample) for _ in range(2)]
    timing = set(TIMING_KEYS)
    strip = [[{k: v for k, v in row.items() if k not in timing} for row in rows] for rows in runs]
    assert strip[0] == strip[1]
    assert all(row["reachable_cells"] > 0 for row in runs[0])


# -- training defaults: every seed they use, read from train/ and benchmarks/ themselves.


def _train_parser_defaults(command: str) -> argparse.Namespace:
    from coverage_envs.cli.train import register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    extra = ["--timesteps", "1"] if command == "ppo" else []
    return parser.parse_args(["train", command, "--generator", "random-16-16-10", "--out", "x", *extra])


def _recipe_defaults(monkeypatch: pytest.MonkeyPatch) -> tuple[Any, argparse.Namespace]:
    """``benchmarks/train_recipe.py`` as a module and its argparse defaults (its parser lives in
    ``main``: the parse is captured before any training)."""

    class Captured(Exception):
        pass

    spec = importlib.util.spec_from_file_location("train_recipe", ROOT / "benchmarks" / "train_recipe.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    captured: dict[str, Any] = {}
    original = argparse.ArgumentParser.parse_args

    def capture(self: argparse.ArgumentParser, args: Any = None, namespace: Any = None) -> Any:
        captured["args"] = original(self, [])
        raise Captured

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", capture)
    with pytest.raises(Captured):
        module.main()
    monkeypatch.undo()
    return module, captured["args"]


def _training_seed_ranges(monkeypatch: pytest.MonkeyPatch) -> dict[str, range]:
    pytest.importorskip("stable_baselines3")
    from train.bc import DATA_SEED_OFFSET, BCConfig
    from train.ppo import EVAL_SEED_OFFSET, PPOConfig
    from train.vec_env import MapSource

    ppo = PPOConfig(source=MapSource("generator", "random-16-16-10"))
    bc = BCConfig(ppo=ppo)
    ranges: dict[str, range] = {}

    def streams(label: str, seed: int, n_envs: int, n_robots: int) -> None:
        # CoverageVecEnv: sub-env j gets seed + j; copy k draws its episodes from seeds[k * n_robots].
        ranges[f"{label}: vector-env episode streams"] = range(seed, seed + n_envs * n_robots)

    def bc_data(label: str, seed: int, episodes: int) -> None:
        first = DATA_SEED_OFFSET + 1000 * seed
        ranges[f"{label}: BC episodes"] = range(first, first + episodes)

    def evaluation(label: str, *counts: int) -> None:
        ranges[f"{label}: periodic / final evaluation"] = range(EVAL_SEED_OFFSET, EVAL_SEED_OFFSET + max(counts))

    streams("PPOConfig", ppo.seed, ppo.n_envs, ppo.n_robots)
    evaluation("PPOConfig", ppo.eval_episodes, ppo.final_eval_episodes)
    bc_data("BCConfig", ppo.seed, bc.episodes)
    for command in ("ppo", "bc"):
        args = _train_parser_defaults(command)
        streams(f"train {command}", args.seed, args.n_envs, args.robots)
        evaluation(f"train {command}", args.eval_episodes, args.final_episodes)
        if command == "bc":
            bc_data("train bc", args.seed, args.episodes)
    module, recipe = _recipe_defaults(monkeypatch)
    recipe_config = module.recipe_config(Path("x"), recipe.arch, True, recipe.seed)
    streams("train_recipe.py", recipe_config.seed, recipe_config.n_envs, recipe_config.n_robots)
    evaluation("train_recipe.py", recipe_config.eval_episodes, recipe_config.final_eval_episodes)
    bc_data("train_recipe.py", recipe.seed, recipe.episodes)
    _mappo_seed_ranges(ranges)
    return ranges


def _mappo_seed_ranges(ranges: dict[str, range]) -> None:
    """MAPPO (``train.mappo``) and every variant of ``benchmarks/train_mappo_recipe.py``: the
    validation seeds they play; their training episodes come from ``SeedSequence(seed)`` spawned
    streams (children with a spawn key), never from an integer episode seed."""
    import sys

    from train.mappo_config import VALIDATION_SEED_OFFSET, MAPPOConfig
    from train.mappo_trainer import mappo_copies
    from train.vec_env import MapSource

    def validation(label: str, *counts: int) -> None:
        ranges[f"{label}: MAPPO validation"] = range(VALIDATION_SEED_OFFSET, VALIDATION_SEED_OFFSET + max(counts))

    mappo = MAPPOConfig(source=MapSource("generator", "random-8-8-10"), robot_counts=(2, 3), n_envs=2)
    validation("MAPPOConfig", mappo.eval_episodes, mappo.final_eval_episodes)
    copies = mappo_copies(mappo, mappo.source)
    assert all(rng.bit_generator.seed_seq.spawn_key for rng in copies.rngs)  # type: ignore[attr-defined]
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        recipe = importlib.import_module("train_mappo_recipe")
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    for variant in recipe.VARIANTS:
        extra = ["--init-from", str(ROOT / "pyproject.toml")] if variant == "finetune" else []
        args = recipe.parse_args(["--variant", variant, *extra])
        validation(f"train_mappo_recipe.py --variant {variant}", args.eval_episodes, args.final_episodes)


def test_training_defaults_never_draw_a_suite_seed(monkeypatch: pytest.MonkeyPatch) -> None:
    ranges = _training_seed_ranges(monkeypatch)
    assert len(ranges) >= 10
    for label, used in ranges.items():
        assert len(used) > 0, label
        for reserved_name, reserved in (("held-out", HELDOUT_SEEDS), ("validation", VALIDATION_SEEDS)):
            assert not _overlap(used, reserved), f"{label} ({used}) overlaps the {reserved_name} seeds {reserved}"
        for suite in SUITES.values():
            for entry in suite.entries:
                assert not _overlap(used, entry.seeds), (label, suite.name, entry.map)


def test_evaluate_help_names_every_suite() -> None:
    from coverage_envs.cli import build_parser

    evaluate = build_parser()._subparsers._group_actions[0].choices["evaluate"]  # type: ignore[union-attr]
    (suite,) = [action for action in evaluate._actions if "--suite" in action.option_strings]
    assert suite.help is not None
    missing = [name for name in SUITES if name not in suite.help.replace("\n", " ")]
    assert not missing, f"evaluate --suite's help does not name {missing}"


def test_the_large_suites_cover_64_x_64_every_size_and_the_paper_maps() -> None:
    held64, mixed, paper = get_suite("heldout-64"), get_suite("heldout-mixed"), get_suite("heldout-paper")
    assert all(set(e.robots) == {4, 8, 16} for e in held64.entries)
    assert {"random", "blobs", "rooms", "maze"} <= {
        e.map.removeprefix("gen:").split("-")[0] for e in held64.entries if e.map.startswith("gen:")
    }
    sizes = {int(e.map.split("-")[1]) for e in mixed.entries}
    robots = {n for e in mixed.entries for n in e.robots}
    assert sizes == {16, 32, 48, 64} and min(robots) == 2 and max(robots) == 16
    assert [e.map for e in paper.entries] == [f"paper-{name}" for name in "abcde"]
    for name in ("64", "mixed", "paper"):
        held, valid = get_suite(f"heldout-{name}"), get_suite(f"validation-{name}")
        assert [(e.map, e.robots) for e in held.entries] == [(e.map, e.robots) for e in valid.entries]
