"""``evaluate`` / ``replay`` / ``plan`` keep the user's work: --out checked first, episodes
appended as they finish, --resume / --overwrite, Ctrl-C and SIGTERM, no leftover workers."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

import baselines.evaluation as evaluation
from baselines.registry import LEARNED_MODELS, make_policy
from coverage_envs.cli import main

ROOT = Path(__file__).resolve().parents[3]
QUICK = ["evaluate", "--policies", "greedy", "--maps", "gen:empty-8-8", "--robots", "2", "--quiet"]


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def _no_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(job: Any) -> dict[str, Any]:
        raise AssertionError("an episode ran before the bad --out was reported")

    monkeypatch.setattr(evaluation, "_run_job", fail)


def test_out_under_a_file_fails_before_any_episode(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    _no_episodes(monkeypatch)
    code, _, err = _run([*QUICK, "--seeds", "0", "--out", str(blocker / "sub")], capsys)
    assert code == 2 and f"{blocker} is a file, not a directory" in err


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        ("ppo:{tmp}/missing.zip", "no model file"),
        ("sac:{tmp}/junk.zip", "unknown model kind 'sac'"),
        ("ppo:{tmp}/junk.zip", "not a zip file"),
    ],
)
def test_every_policy_spec_is_checked_and_loaded_before_any_episode(
    policy: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A model that is absent, of an unknown kind or does not load stops evaluate with one line and
    exit 2 before the first episode, even one of a good policy listed before it."""
    (tmp_path / "junk.zip").write_text("not a model")
    _no_episodes(monkeypatch)
    spec = policy.format(tmp=tmp_path)
    code, out, err = _run(
        [*QUICK[:2], f"greedy,{spec}", *QUICK[3:], "--seeds", "0", "--out", str(tmp_path / "o")], capsys
    )
    assert code == 2, (out, err)
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o" / "episodes.csv").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_out_fails_before_any_episode(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    _no_episodes(monkeypatch)
    code, _, err = _run([*QUICK, "--seeds", "0", "--out", str(locked)], capsys)
    assert code == 2 and "not a writable directory" in err


def test_episodes_are_appended_as_they_finish_and_ctrl_c_keeps_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "run"
    real = evaluation._run_job
    calls: list[Any] = []

    def interrupt_third(job: Any) -> dict[str, Any]:
        calls.append(job)
        if len(calls) == 3:
            # The two finished episodes are already in the file when the third starts.
            assert len(_csv_rows(out / "episodes.csv")) == 2
            raise KeyboardInterrupt
        return real(job)

    monkeypatch.setattr(evaluation, "_run_job", interrupt_third)
    code, _, err = _run([*QUICK, "--seeds", "0-4", "--out", str(out)], capsys)
    assert code == 130
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "interrupted: kept 2 episodes" in lines[0] and "--resume" in lines[0], err
    assert [row["seed"] for row in _csv_rows(out / "episodes.csv")] == ["0", "1"]

    # A second run into the same --out refuses; --resume plays only the missing seeds.
    code, _, err = _run([*QUICK, "--seeds", "0-4", "--out", str(out)], capsys)
    assert code == 2 and "--overwrite" in err and "--resume" in err
    calls.clear()
    monkeypatch.setattr(evaluation, "_run_job", lambda job: (calls.append(job), real(job))[1])
    code, stdout, _ = _run([*QUICK, "--seeds", "0-4", "--out", str(out), "--resume"], capsys)
    assert code == 0 and sorted(job[3] for job in calls) == [2, 3, 4]
    assert "resumed: 2 episodes from the earlier run, 3 played now" in stdout
    assert sorted(int(row["seed"]) for row in _csv_rows(out / "episodes.csv")) == [0, 1, 2, 3, 4]
    assert "| 5 |" in (out / "summary.md").read_text()  # the summary counts all five episodes

    # Resuming with fewer seeds keeps the other rows in the file but leaves them out of the summary.
    code, stdout, _ = _run([*QUICK, "--seeds", "0-1", "--out", str(out), "--resume"], capsys)
    assert code == 0 and "3 rows of" in stdout and "not episodes of this run" in stdout
    assert "| 2 |" in (out / "summary.md").read_text() and len(_csv_rows(out / "episodes.csv")) == 5

    # --overwrite starts anew.
    calls.clear()
    code, _, _ = _run([*QUICK, "--seeds", "7", "--out", str(out), "--overwrite"], capsys)
    assert code == 0 and [row["seed"] for row in _csv_rows(out / "episodes.csv")] == ["7"]


def test_a_mistyped_run_neither_blocks_nor_overwrites(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    typo = ["evaluate", "--policies", "greedy,nope", "--maps", "gen:empty-8-8", "--robots", "2", "--quiet"]
    assert _run([*typo, "--seeds", "0", "--out", str(out)], capsys)[0] == 2
    assert _run([*QUICK, "--seeds", "0", "--out", str(out)], capsys)[0] == 0  # nothing to refuse
    assert _run([*typo, "--seeds", "0", "--out", str(out), "--overwrite"], capsys)[0] == 2
    assert [row["seed"] for row in _csv_rows(out / "episodes.csv")] == ["0"]  # the good run is kept


def test_seeds_are_bounded_before_any_list_is_built(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    started = time.perf_counter()
    code, _, err = _run([*QUICK, "--seeds", "0-1000000000", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "--seeds" in err and "1,000,000,001 seeds" in err and "100,000" in err
    assert time.perf_counter() - started < 5


def test_suite_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["evaluate", "--suite", "heldout-16", "--robots", "2", "--out", str(tmp_path / "a")], capsys)
    assert code == 2 and "fixes the maps, robots and seeds" in err
    code, _, err = _run(["evaluate", "--suite", "nope", "--out", str(tmp_path / "b")], capsys)
    assert code == 2 and "unknown suite 'nope'" in err
    both = ["evaluate", "--suite", "heldout-16", "--maps", "paper-d", "--out", str(tmp_path / "c")]
    code, _, err = _run(both, capsys)
    assert code == 2 and "not allowed with argument" in err


def test_leaderboard_for_maps_runs_the_expert_as_reference(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "board"
    code, _, _ = _run([*QUICK, "--seeds", "0-1", "--leaderboard", "--out", str(out)], capsys)
    assert code == 0
    text = (out / "leaderboard.md").read_text()
    assert "expert (reference)" in text and "| greedy |" in text
    assert {row["policy"] for row in _csv_rows(out / "episodes.csv")} == {"greedy", "expert"}
    assert (out / "leaderboard.png").read_bytes()[:4] == b"\x89PNG"
    summary = (out / "summary.md").read_text()  # the cost of each policy, greedy's as the unit
    assert "## Inference cost per policy" in summary and "episode time x greedy |" in summary
    assert "| greedy | 2 |" in summary and "1.00 [1.00, 1.00] |" in summary


def test_unreachable_cells_are_named_by_plan_and_evaluate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    two_parts = tmp_path / "two.map"
    two_parts.write_text("type octile\nheight 4\nwidth 6\nmap\n..@...\n..@@@@\n@@@...\n......\n")
    code, stdout, _ = _run(["plan", "--map", str(two_parts), "--starts", "0,0", "--no-figure",
                            "--out", str(tmp_path / "p")], capsys)
    assert code == 0 and "coverage 100.0%" in stdout
    assert "12 of 16 free cells are unreachable from the starts" in stdout
    code, stdout, _ = _run(["evaluate", "--policies", "greedy", "--maps", str(two_parts), "--robots", "1",
                            "--seeds", "0", "--quiet", "--out", str(tmp_path / "e")], capsys)
    assert code == 0 and "free cells (mean per episode) are unreachable from the starts" in stdout
    assert _csv_rows(tmp_path / "e" / "episodes.csv")[0]["unreachable_cells"] == "7"  # spread starts: the 9-cell part


def test_plan_out_and_negative_starts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["plan", "--map", "paper-d", "--robots", "2", "--out", ""], capsys)
    assert code == 2 and "--out" in err and "empty" in err
    for starts in ("-1,-1", "-1,2;3,4"):
        code, _, err = _run(["plan", "--map", "paper-d", "--starts", starts, "--out", str(tmp_path / "n")], capsys)
        assert code == 2 and "off the map" in err and "expected one argument" not in err


def test_plan_says_when_a_map_is_large(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import coverage_envs.cli.plan as plan_cli

    monkeypatch.setattr(plan_cli, "LARGE_MAP_CELLS", 500)
    code, _, err = _run(["plan", "--map", "paper-d", "--robots", "2", "--no-figure", "--out", str(tmp_path)], capsys)
    assert code == 0 and "planning a map of 883 cells; expect about" in err
    assert "DARP division done" in err and "polish done" in err  # the planner's progress, stage by stage
    assert plan_cli.estimated_plan_seconds(2 * 500_000) == pytest.approx(2 * plan_cli.estimated_plan_seconds(500_000))
    monkeypatch.setenv("COVERAGE_ENVS_NUMBA", "0")  # the pure-Python walks' reference
    cells, seconds = plan_cli.REFERENCE_PLAN_PYTHON
    assert plan_cli.estimated_plan_seconds(cells) == pytest.approx(seconds)


def test_evaluate_says_when_the_planner_meets_a_large_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _no_episodes(monkeypatch)
    argv = ["evaluate", "--policies", "expert", "--maps", "gen:random-3000-3000-10", "--seeds", "0", "--quiet",
            "--out", str(tmp_path / "a")]
    with pytest.raises(AssertionError, match="an episode ran"):  # the note comes before the first episode
        main(argv)
    err = capsys.readouterr().err
    assert "gen:random-3000-3000-10 has 9,000,000 cells; each planner episode plans for about" in err


@pytest.mark.parametrize("name", ["o.png", "dir"])
def test_replay_out_is_checked_before_the_episode(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import coverage_envs.grid_coverage_v0 as v0

    (tmp_path / "dir").mkdir()
    monkeypatch.setattr(v0, "parallel_env", lambda **kwargs: pytest.fail("the episode ran first"))
    code, _, err = _run(["replay", "--map", "paper-d", "--robots", "2", "--out", str(tmp_path / name)], capsys)
    assert code == 2 and "--out" in err and ".gif" in err


def test_learned_names_resolve_to_shipped_models() -> None:
    assert set(LEARNED_MODELS) >= {"learned", "learned-32", "learned-rl"}
    for shipped in LEARNED_MODELS.values():
        assert shipped.path.is_file() and shipped.path.suffix == ".zip"
    pytest.importorskip("sb3_contrib")
    assert make_policy("learned").name == "learned"


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _ctrl_c_as_in_a_terminal() -> None:
    """The child's SIGINT as a foreground terminal's (a test run started as a background job
    inherits SIGINT ignored, and evaluate rightly leaves an ignored Ctrl-C ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("how", ["sigterm", "sigint", "parent-killed"])
def test_pool_workers_die_with_evaluate(how: str, tmp_path: Path) -> None:
    argv = [sys.executable, "-m", "coverage_envs", "evaluate", "--policies", "random", "--maps",
            "gen:random-16-16-10", "--robots", "2", "--seeds", "0-200", "--workers", "2", "--quiet",
            "--out", str(tmp_path / "o")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    process = subprocess.Popen(
        argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_ctrl_c_as_in_a_terminal
    )
    try:
        deadline = time.monotonic() + 120
        workers: list[int] = []
        while len(workers) < 2 and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.2)
            workers = _children(process.pid)
        assert len(workers) == 2, "the pool workers did not start"
        time.sleep(1.0)
        process.send_signal({"sigterm": signal.SIGTERM, "sigint": signal.SIGINT}.get(how, signal.SIGKILL))
        code = process.wait(timeout=60)
        _, err = process.communicate()
        if how == "sigterm":
            assert code == 143 and "terminated (SIGTERM): kept" in err, err
        if how == "sigint":  # Ctrl-C: one line, no traceback
            assert code == 130 and "interrupted: kept" in err and "Traceback" not in err, err
        deadline = time.monotonic() + 20
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)], "pool workers outlived evaluate"
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


@pytest.mark.parametrize("how", ["sigint", "sigterm"])
def test_a_stop_lost_where_python_drops_exceptions_still_stops(
    how: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A Ctrl-C or SIGTERM whose exception Python drops (raised inside a __del__ or a weakref
    callback) still stops the run at the next finished episode, with the rows kept."""
    real = evaluation.evaluate_episodes
    number = {"sigint": signal.SIGINT, "sigterm": signal.SIGTERM}[how]

    def with_a_dropped_stop(*args: Any, on_row: Any, **kwargs: Any) -> Any:
        def row_then_dropped_signal(row: dict[str, Any]) -> None:
            try:
                signal.raise_signal(number)  # the handler raises here ...
            except BaseException:  # ... and, as in a __del__, the exception goes nowhere
                pass
            on_row(row)

        return real(*args, on_row=row_then_dropped_signal, **kwargs)

    monkeypatch.setattr(evaluation, "evaluate_episodes", with_a_dropped_stop)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # as at a terminal
    try:
        code = main(["evaluate", "--policies", "random", "--maps", "gen:random-8-8-10", "--robots", "1",
                     "--seeds", "0-3", "--quiet", "--out", str(tmp_path / "o")])
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)
    assert code == {"sigint": 130, "sigterm": 143}[how]
    assert "kept 1 episodes of this run" in capsys.readouterr().err
    with (tmp_path / "o" / "episodes.csv").open() as handle:
        assert len(list(csv.DictReader(handle))) == 1


def test_model_policies_load_once_per_file_version(tmp_path: Path) -> None:
    shipped = LEARNED_MODELS["learned"].path
    pytest.importorskip("sb3_contrib")
    copy = tmp_path / "model.zip"
    copy.write_bytes(shipped.read_bytes())
    spec = f"{LEARNED_MODELS['learned'].kind}:{copy}"
    first = evaluation._policy_for(spec)
    assert evaluation._policy_for(spec) is first
    os.utime(copy, ns=(time.time_ns(), time.time_ns() + 10**9))  # the file is rewritten
    assert evaluation._policy_for(spec) is not first
