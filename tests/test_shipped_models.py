"""The shipped models and the model kinds come from entry points (``pyproject.toml``): names that
resolve, clear errors, a model card beside each model that agrees with it, and a wheel install that
plays ``learned`` outside the checkout."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

import baselines.registry as registry
from baselines.registry import LEARNED_MODELS, MODEL_KINDS, ShippedModel, make_policy, model_file, policy_names

tomllib = pytest.importorskip("tomllib")  # Python 3.11+
ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file())
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
ENTRY_POINTS = PYPROJECT["project"]["entry-points"]
SHIPPED = ("learned", "learned-32", "learned-rl", "learned-online")
KINDS = ("ppo", "maskable-ppo", "bc", "mappo", "rllib")


def test_the_installed_metadata_has_the_entry_points_of_pyproject() -> None:
    """The test environment's install is current (else: pip install -e . again)."""
    for group in (registry.MODEL_KINDS_GROUP, registry.SHIPPED_MODELS_GROUP):
        declared = ENTRY_POINTS[group]
        installed = {point.name: point.value for point in metadata.entry_points(group=group)}
        assert installed == declared, f"installed entry points of {group} are stale: pip install -e ."


def test_every_kind_and_shipped_name_of_today_resolves() -> None:
    assert set(MODEL_KINDS) == set(KINDS) and set(LEARNED_MODELS) == set(SHIPPED)
    assert registry.DIRECTORY_KINDS == {"rllib"}
    names = policy_names()
    assert set(SHIPPED) <= set(names) and {f"{kind}:PATH" for kind in KINDS} <= set(names)
    for name in SHIPPED:
        shipped = LEARNED_MODELS[name]
        assert isinstance(shipped, ShippedModel) and shipped.kind in MODEL_KINDS
        assert shipped.path.is_file() and shipped.path.name == "model.zip"
        assert shipped.path.parent.name == name and shipped.path.is_relative_to(ROOT / "train" / "shipped")
        assert model_file(name) == (shipped.kind, shipped.path)
        assert registry.is_model_spec(name)


def test_a_shipped_model_plays_under_its_name() -> None:
    pytest.importorskip("torch")
    assert make_policy("learned").name == "learned"


def test_an_unknown_kind_lists_the_known_ones(tmp_path: Path) -> None:
    (tmp_path / "m.zip").write_bytes(b"")
    with pytest.raises(ValueError, match=r"unknown model kind 'nope' in 'nope:.*'; kinds: bc, mappo, maskable-ppo"):
        model_file(f"nope:{tmp_path / 'm.zip'}")


def _registered(group: str, points: dict[str, str], build: object) -> registry._Registered[object]:
    table: registry._Registered[object] = registry._Registered(group, build)  # type: ignore[arg-type]
    table.__dict__["entry_points"] = {name: metadata.EntryPoint(name, value, group) for name, value in points.items()}
    return table


def test_no_registered_kinds_says_to_install_the_package(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setattr(registry, "MODEL_KINDS", _registered(registry.MODEL_KINDS_GROUP, {}, str))
    with pytest.raises(ValueError, match=r"kinds: none registered: install the coverage-envs package"):
        model_file(f"ppo:{tmp_path}")


def test_no_registered_shipped_models_says_to_install_the_package(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(registry, "LEARNED_MODELS", _registered(registry.SHIPPED_MODELS_GROUP, {}, str))
    with pytest.raises(ValueError, match=r"unknown policy 'learned'; .*\(shipped models: none registered: install"):
        make_policy("learned")


def test_a_missing_train_extra_says_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    loaders = _registered(registry.MODEL_KINDS_GROUP, {"mappo": "no_such_module_of_the_test:load"}, lambda p: p.load())
    monkeypatch.setattr(registry, "_LOADERS", loaders)
    with pytest.raises(ValueError, match=r"'learned' needs the training extra: pip install 'coverage-envs\[train\]'"):
        make_policy("learned")


def test_a_shipped_model_without_its_file_is_refused_by_name(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    gone = ShippedModel("mappo", tmp_path / "model.zip", "installed without its data files")
    monkeypatch.setattr(registry, "LEARNED_MODELS", {"learned": gone})
    with pytest.raises(ValueError, match=r"'learned' is the shipped model .*model.zip, which is missing"):
        make_policy("learned")


def test_a_shipped_entry_point_of_the_wrong_type_is_refused() -> None:
    table = _registered(registry.SHIPPED_MODELS_GROUP, {"x": "baselines.registry:DIRECTORY_KINDS"}, registry._shipped)
    with pytest.raises(ValueError, match=r"shipped model 'x': its entry point .* is not a ShippedModel"):
        table["x"]


@pytest.mark.parametrize("name", SHIPPED)
def test_the_model_card_agrees_with_the_model(name: str) -> None:
    """Recipe command, the observation settings stored in the zip, held-out figures, the curve."""
    folder = LEARNED_MODELS[name].path.parent
    card = LEARNED_MODELS[name].card.read_text()
    recipe = {"learned-rl": "coverage-envs train mappo "}.get(name, "coverage-envs train dagger ")
    assert re.search(rf"```bash\n{recipe}", card), "the recipe is a coverage-envs command"
    with zipfile.ZipFile(folder / "model.zip") as archive:
        stored = json.loads(archive.read("mappo.json"))["observation"]
    blocks = re.findall(r"## Observation settings.*?```json\n(.*?)\n```", card, flags=re.DOTALL)
    assert len(blocks) == 1 and json.loads(blocks[0]) == stored
    figure = {"learned": "1.18 [1.16, 1.20]", "learned-32": "1.17 [1.15, 1.19]", "learned-rl": "1.89 [1.79, 1.98]",
              "learned-online": "1.20 [1.17, 1.22]"}  # fmt: skip
    assert f"| `{name}` | 100 | {figure[name]} |" in card
    curve = folder / "learning_curve.png"
    assert "(learning_curve.png)" in card and curve.stat().st_size < 200_000


def test_pyproject_ships_the_model_folders_as_package_data() -> None:
    patterns = PYPROJECT["tool"]["setuptools"]["package-data"]["train.shipped"]
    assert "train.shipped" in PYPROJECT["tool"]["setuptools"]["packages"]
    folder = ROOT / "train" / "shipped"
    shipped = {str(p.relative_to(folder)) for pattern in patterns for p in folder.glob(pattern)}
    expected = {f"{name}/{file}" for name in SHIPPED for file in ("model.zip", "MODEL_CARD.md", "learning_curve.png")}
    assert shipped == expected


def _copy_of_the_sources(target: Path) -> Path:
    """The checkout without its build outputs, caches and runs (a build in place would leave
    ``build/`` behind and could pick stale files from it)."""
    ignore = shutil.ignore_patterns(
        ".git", "*.egg-info", "build", "dist", "__pycache__", ".*cache", ".hypothesis", ".venv*", "runs", "results"
    )
    shutil.copytree(ROOT, target, ignore=ignore)
    return target


@pytest.mark.slow
def test_a_wheel_install_plays_learned_outside_the_checkout(tmp_path: Path) -> None:
    """``pip wheel`` (offline: this environment's setuptools, no isolated build), ``pip install
    --target`` a fresh directory, then ``coverage-envs evaluate --policies learned`` from another
    directory with only that one on ``PYTHONPATH``: the packages, the entry points and the model
    file all come from the installed wheel (the dependencies from this environment)."""
    pytest.importorskip("torch")
    pytest.importorskip("setuptools", minversion="77")  # pyproject's build-system requirement
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    source = _copy_of_the_sources(tmp_path / "source")
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", tmp_path / "wheel", source], check=True)
    (wheel,) = (tmp_path / "wheel").glob("coverage_envs-*.whl")
    site = tmp_path / "site"
    subprocess.run([*pip, "install", "--no-deps", "--no-index", "--target", site, wheel], check=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run(
        [sys.executable, "-c", "import baselines.registry as r, train; print(train.__file__); "
         "print(r.LEARNED_MODELS['learned'].path)"],
        cwd=elsewhere, env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    for line in where.stdout.split():
        assert Path(line).is_relative_to(site), f"{line} is not from the installed wheel"
    out = tmp_path / "x"
    command = [site / "bin" / "coverage-envs", "evaluate", "--policies", "learned", "--maps", "paper-a",
               "--robots", "2", "--seeds", "0", "--out", out]  # fmt: skip
    subprocess.run(command, cwd=elsewhere, env=env, check=True, capture_output=True, text=True)
    with (out / "episodes.csv").open(newline="") as handle:
        (row,) = list(csv.DictReader(handle))
    assert row["policy"] == "learned" and row["map"] == "paper-a"
    assert row["terminated"] == "True" and float(row["coverable_rate"]) == 1.0
