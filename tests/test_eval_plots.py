"""Evaluation plots (baselines/evaluation/plots.py): titles and panels that match the data."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from baselines.evaluation import plots as eval_plots


def test_keep_v0_gets_no_reform_panels():
    """Catches 'reform' panels for a scenario that never reassigns slots (keep-v0), and their
    loss where a reform happens (reform-v0, obstacle-v0)."""
    assert not any(k.startswith("reform_") for k in eval_plots.plot_metrics("keep-v0"))
    for sc in ("reform-v0", "obstacle-v0"):
        assert {"reform_time", "reform_path_length"} <= set(eval_plots.plot_metrics(sc))


def test_trajectory_title_names_the_seed_shown(tmp_path, monkeypatch):
    """Catches a title that says 'seed 0' whatever the first evaluated seed was."""
    figures = []
    make = eval_plots.new_figure

    def keep(*args, **kwargs):
        fig = make(*args, **kwargs)
        figures.append(fig)
        return fig

    monkeypatch.setattr(eval_plots, "new_figure", keep)
    n = 3
    cell = SimpleNamespace(comm=SimpleNamespace(name="default"), scenario="keep-v0", policy="random",
                           trajectory=np.cumsum(np.ones((5, n, 2)), axis=0), group=np.zeros(n, int),
                           obstacles=np.zeros((0, 3)), slots=np.zeros((n, 2)),
                           episodes={"formation_error_final": np.array([0.5])})
    eval_plots.plot_trajectory_grid([cell], tmp_path / "t.png", seed=1000)
    assert "seed 1000" in figures[-1].get_suptitle()
    assert (tmp_path / "t.png").is_file()
