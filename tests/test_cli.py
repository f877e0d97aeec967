"""The ``uuv-env`` command line (baselines/cli.py) and the rl-extra errors."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from baselines import cli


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


def test_unknown_policy_names_the_registered_ones(tmp_path):
    """Catches a typo'd policy treated as a missing file without saying what is registered."""
    with pytest.raises(ValueError, match="consensus.*random"):
        cli.main(["demo", "--policy", str(tmp_path / "no-such-model"), "--out", str(tmp_path)])


@pytest.mark.parametrize("argv", [["evaluate", "--seeds", "1"], ["train", "--out", "x"]])
def test_missing_rl_extra_gives_the_install_hint(monkeypatch, argv):
    """Catches a bare ModuleNotFoundError when SB3 / torch are not installed."""
    from uuv_env.extras import MissingExtraError

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(MissingExtraError, match=r"install the rl extra: pip install -e '\.\[rl\]'"):
        cli.main(argv)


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


def test_demo_of_a_decision_period_model_reports_real_time(tmp_path, capsys, monkeypatch):
    """Catches `demo --policy models/keep-v1` counting its 0.5 s decisions as 0.1 s steps (it
    printed "180 steps of 0.1 s" and drew an 18 s axis for a 90 s episode)."""
    pytest.importorskip("stable_baselines3")
    figures = []
    plot = cli.plot_demo
    monkeypatch.setattr(cli, "plot_demo", lambda *a, **k: figures.append(plot(*a, **k)))
    assert cli.main(["demo", "--policy", "models/keep-v1", "--max-cycles", "50", "--threads", "1",
                     "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "10 steps of 0.5 s, 5 s simulated" in out
    line = figures[0].axes[1].lines[0]
    np.testing.assert_allclose(line.get_xdata(), np.arange(11) * 0.5)
    assert figures[0].axes[1].get_xlim()[1] < 6.0


def test_demo_of_a_residual_model_steps_every_control_period(tmp_path, capsys):
    """A residual model acts every control period (its base law runs inside the policy)."""
    pytest.importorskip("stable_baselines3")
    assert cli.main(["demo", "--policy", "models/keep-v1-long-delay", "--max-cycles", "20",
                     "--threads", "1", "--out", str(tmp_path)]) == 0
    assert "20 steps of 0.1 s, 2 s simulated" in capsys.readouterr().out
