"""Evaluation plots (baselines/evaluation/plots.py): titles and panels that match the data."""

from __future__ import annotations

from pathlib import Path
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


def _row(scenario: str, policy: str = "consensus:iaco", comm: str = "default", episodes: int = 20,
         **means: float) -> dict:
    """A table row as ``table_rows`` makes it, every metric finite unless given."""
    row = dict(scenario=scenario, comm=comm, policy=policy, max_delay_s=0.3, realised_delay_s=0.3,
               packet_loss=0.0, episodes=episodes, terminated=0, learning_budget="", error="")
    for key in eval_plots.METRICS:
        m = means.get(key, 539.0 if key == "reform_path_length" else 1.0)
        row.update({f"{key}_mean": m, f"{key}_ci95": 0.1, f"{key}_n": episodes})
    return row


def test_reform_metrics_show_a_dash_where_the_scenario_never_reforms():
    """Catches a reform path and time printed for keep-v1, which has no reform event (the value
    is the path sailed until the error first settled), and their loss where a reform happens."""
    assert not eval_plots.has_reform_event("keep-v1")
    assert all(eval_plots.has_reform_event(sc) for sc in ("reform-v1", "obstacle-v1", "obstacle-v0"))
    keep, reform = _row("keep-v1"), _row("reform-v1")
    assert not eval_plots.applies(keep, "reform_time") and eval_plots.applies(keep, "collisions")
    wide = eval_plots.to_markdown([keep, reform]).splitlines()
    assert "539" not in wide[2] and "539" in wide[3]
    compact = eval_plots.compact_table([keep, reform])
    keep_line = next(line for line in compact.splitlines() if line.startswith("default"))
    assert "539" not in keep_line and keep_line.split()[-3:-1] == ["-", "-"]
    assert "539" in compact.split("reform-v1")[1]


def test_printed_report_fits_120_columns_with_long_labels():
    """Catches the printed evaluation table running to 300 columns (every metric and the
    training budget in one row) or losing a policy's row when its label is too long."""
    long_label = "ppo residual on consensus:/a/very/long/checkout/path/models/obstacle-v1 [iaco-2opt]"
    rows = [_row(sc, p, comm) for sc in ("keep-v1", "obstacle-v1")
            for comm in ("none", "1.5margin+loss0.3") for p in ("consensus:iaco", long_label)]
    rows.append({**_row("obstacle-v1", "ppo:broken"), "error": "RunFileError: manifest"})
    notes = ["keep-v1 never plans: consensus:iaco = consensus, not repeated " * 4]
    text = eval_plots.terminal_report(rows, notes, list(range(1000, 1020)), full=Path("out/results.md"))
    lines = text.splitlines()
    assert max(map(len, lines)) <= 120, max(lines, key=len)
    assert sum("…" in line and "obstacle-v1 [iaco-2opt]" in line for line in lines) == 4
    assert any(line.split()[2] == "failed" for line in lines if "ppo:broken" in line)
    assert "out/results.md" in text and "formed" in text
