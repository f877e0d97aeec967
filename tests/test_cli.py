"""The ``uuv-env`` command line (baselines/cli.py) and the rl-extra errors."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest

from baselines import cli

ROOT = Path(__file__).resolve().parents[1]


def test_help_lists_every_subcommand(capsys):
    """Catches `uuv-env --help` showing only the demo's options."""
    with pytest.raises(SystemExit) as done:
        cli.main(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    for name in ("demo", "scenarios", "evaluate", "train"):
        assert name in text


def test_scenarios_subcommand_prints_the_registry(capsys):
    """Catches a scenario list that differs from the registry."""
    from uuv_env import list_scenarios

    assert cli.main(["scenarios"]) == 0
    assert capsys.readouterr().out.split() == list_scenarios()


def test_demo_writes_plot_and_titles_the_seed(tmp_path, capsys):
    """Catches a demo that fails to run or a plot file under another name."""
    assert cli.main(["demo", "--scenario", "keep-v0", "--max-cycles", "3", "--seed", "4",
                     "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "seed 4" in out and (tmp_path / "demo_keep-v0_consensus.png").is_file()


def test_demo_with_a_trained_model_uses_its_config(tmp_path, capsys):
    """Catches `demo --policy PATH` ignoring the model or its training config."""
    pytest.importorskip("stable_baselines3")
    from pathlib import Path

    model = Path(__file__).resolve().parents[1] / "models" / "keep-v0"
    assert cli.main(["demo", "--policy", str(model), "--max-cycles", "3",
                     "--out", str(tmp_path)]) == 0
    assert "scenario keep-v0" in capsys.readouterr().out
    assert (tmp_path / "demo_keep-v0_keep-v0.png").is_file()


def test_demo_prints_no_reform_figures_where_nothing_reforms(tmp_path, capsys):
    """Catches the demo printing a reform time and path for keep-v1, which has no reform event
    (the figures are the path sailed until the error first settled), and hiding them where a
    reform happens."""
    assert cli.main(["demo", "--scenario", "keep-v1", "--max-cycles", "30", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("- (no reform event)") == 2
    assert cli.main(["demo", "--scenario", "reform-v1", "--max-cycles", "3", "--out", str(tmp_path)]) == 0
    assert "no reform event" not in capsys.readouterr().out


def test_demo_counts_steps_of_a_decision_period_model(tmp_path, capsys):
    """Catches the demo labelling a model's 0.5 s decisions as 0.1 s steps (and so drawing its
    error curve over a fifth of the real time)."""
    pytest.importorskip("stable_baselines3")
    assert cli.main(["demo", "--policy", str(ROOT / "models" / "keep-v1"), "--max-cycles", "20",
                     "--out", str(tmp_path)]) == 0
    assert "4 steps of 0.5 s" in capsys.readouterr().out


def test_unknown_policy_names_the_registered_ones(tmp_path, capsys):
    """Catches a typo'd policy treated as a missing file without saying what is registered."""
    assert cli.main(["demo", "--policy", str(tmp_path / "no-such-model"), "--out", str(tmp_path)]) == 2
    assert re.search("consensus.*random", capsys.readouterr().err)


def _one_error_line(capsys, prog: str) -> str:
    """The single stderr line of a failed command, after checking it is one line from ``prog``."""
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), err
    return lines[0]


USER_ERRORS = [
    (["demo", "--policy", "no-such-policy"], "uuv-env demo", "neither a registered policy"),
    (["--max-cycles", "0"], "uuv-env demo", "max_cycles=0"),
    (["evaluate", "--scenarios", "nope-v1", "--seeds", "1"], "uuv-env evaluate", "unknown scenario 'nope-v1'"),
    (["evaluate", "--set", "no_such_key=1"], "uuv-env evaluate", "unknown config key"),
    (["evaluate", "--policies", "no/such/dir"], "uuv-env evaluate", "policy 'no/such/dir'"),
    (["train"], "uuv-env train", "--out is required"),
    (["train", "--resume", "no/such/run"], "uuv-env train", "not a directory"),
    (["train", "--out", "x", "--set", "bad"], "uuv-env train", "expected key=value"),
]


@pytest.mark.parametrize("argv, prog, message", USER_ERRORS, ids=[" ".join(a) for a, _, _ in USER_ERRORS])
def test_user_errors_are_one_line_with_exit_status_2(argv, prog, message, capsys, tmp_path, monkeypatch):
    """Catches a 13-31-line traceback around a clear message (a bad value, an unknown registry
    name or config key, a missing file or run) instead of one line on stderr and status 2."""
    if argv[0] in ("evaluate", "train"):
        pytest.importorskip("stable_baselines3")
    monkeypatch.chdir(tmp_path)  # nothing a failing command writes lands in the checkout
    assert cli.main(argv) == 2
    assert message in _one_error_line(capsys, prog)
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())


def test_debug_shows_the_traceback_of_a_user_error(tmp_path):
    """Catches --debug swallowed by the one-line report (or passed on as an unknown argument),
    wherever it stands on the command line."""
    for argv in (["--debug", "demo", "--policy", "nope"], ["demo", "--policy", "nope", "--debug"]):
        with pytest.raises(ValueError, match="neither a registered policy"):
            cli.main([*argv, "--out", str(tmp_path)])


def test_a_bug_keeps_its_traceback(monkeypatch):
    """Catches the one-line report hiding real bugs: an unexpected exception type propagates."""
    def broken(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "demo", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        cli.main(["demo"])


def test_help_lists_debug(capsys):
    """Catches --debug missing from the help of uuv-env and its subcommands."""
    for argv in (["--help"], ["demo", "--help"], ["evaluate", "--help"], ["train", "--help"]):
        if argv[0] in ("evaluate", "train"):
            pytest.importorskip("stable_baselines3")
        with pytest.raises(SystemExit):
            cli.main(argv)
        assert "--debug" in capsys.readouterr().out, argv


@pytest.mark.parametrize("module", ["baselines.evaluation.evaluate", "baselines.learning.train",
                                    "baselines.cli"])
def test_module_entry_points_report_one_line(module, tmp_path):
    """Catches ``python -m baselines.evaluation.evaluate`` / ``baselines.learning.train`` (the
    commands the docs quote) still printing a traceback for a user error."""
    import subprocess

    pytest.importorskip("stable_baselines3")
    argv = ["--scenarios", "nope-v1"] if module.endswith("evaluate") else ["--scenario", "nope-v1"]
    if module == "baselines.cli":
        argv = ["evaluate", *argv]
    done = subprocess.run([sys.executable, "-m", module, *argv, "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().count("\n") == 0 and "unknown scenario 'nope-v1'" in done.stderr


@pytest.mark.parametrize("argv", [["evaluate", "--seeds", "1"], ["train", "--out", "x"]])
def test_missing_rl_extra_gives_the_install_hint(monkeypatch, argv, capsys):
    """Catches a bare ModuleNotFoundError when SB3 / torch are not installed, and a hint without
    the torch pin that the README's install uses (an unpinned torch pulls a CUDA build)."""
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    assert cli.main(argv) == 2
    line = _one_error_line(capsys, f"uuv-env {argv[0]}")
    assert 'pip install torch==2.13.0 && pip install -e ".[rl]"' in line
    readme = (ROOT / "README.md").read_text()
    assert "pip install torch==2.13.0 && pip install -e \".[rl" in readme


def test_make_vec_env_without_rl_extra_gives_the_install_hint(monkeypatch):
    """Catches make_vec_env failing deep in an import chain without the rl extra."""
    import uuv_env
    from uuv_env.extras import MissingExtraError

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(MissingExtraError, match="rl extra"):
        uuv_env.make_vec_env("keep-v0", num_envs=1)
    assert issubclass(MissingExtraError, ImportError)


def test_train_defaults_to_one_torch_thread():
    """Catches `uuv-env train` inheriting torch's default thread count (5-10x slower PPO on a
    shared 2-core machine); 0 keeps torch's default."""
    from baselines.learning.train import build_parser

    assert build_parser().parse_args(["--out", "x"]).threads == 1
    assert build_parser().parse_args(["--out", "x", "--threads", "0"]).threads == 0


def test_console_script_points_at_this_cli():
    """Catches a pyproject entry point left at the old uuv_env.cli after the move."""
    import importlib
    from pathlib import Path

    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    data = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    module, _, func = data["project"]["scripts"]["uuv-env"].partition(":")
    assert getattr(importlib.import_module(module), func) is cli.main
