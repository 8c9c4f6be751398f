"""The teacher ablation script's options: ``--only`` picks variant rows by label prefix."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest


def _script(monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    return importlib.import_module("teacher_ablation")


def test_only_keeps_the_label_prefixes_and_names_a_prefix_that_matches_nothing(monkeypatch, capsys) -> None:
    script = _script(monkeypatch)
    args = script.parse_args(["--only", "hand rule in corridors only, greedy-team"])
    assert args.only == ("hand rule in corridors only", "greedy-team")
    assert script.parse_args([]).only is None
    with pytest.raises(SystemExit):
        script.parse_args(["--only", "no such row"])
    assert "--only" in capsys.readouterr().err
    assert script.VARIANTS["hand rule in corridors only, hand_obstacles 7 (= greedy-corridor)"] == {"hand_obstacles": 7}
