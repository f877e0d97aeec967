"""Every code block of docs/own_policy.md runs, in order, in one namespace."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "own_policy.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_guide_has_a_block_per_section():
    assert len(_blocks()) >= 7


def test_every_block_runs(tmp_path, monkeypatch, capsys):
    """Catches a guide that drifted from the API: each block is executed as written (from an
    empty folder, so "models/..." resolves through the repository and "out/" is new)."""
    pytest.importorskip("stable_baselines3")
    import torch

    threads = torch.get_num_threads()
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for i, block in enumerate(_blocks()):
                exec(compile(block, f"{DOC.name} block {i + 1}", "exec"), scope)
    finally:
        torch.set_num_threads(threads)
    out = capsys.readouterr().out
    assert "PPO residual on consensus (obstacle-v1)" in out
    assert "FollowBatched + shield" in out and "PPO (keep-v1) + shield" in out
    assert (tmp_path / "out" / "obstacle-v1.json").is_file()
    rows, mine, batched = scope["rows"], scope["mine"], scope["batched"]
    assert scope["run"].time[-1] == pytest.approx(30.0)
    assert abs(scope["infos"]["uuv_0"]["formation_error_mean"]
               - scope["run"].summary["formation_error_mean"][0]) < 1e-3
    assert len(scope["records"]) == 2 * 4 * 2  # delays x policies x seeds
    assert mine[0]["policy"] == "FollowTheFormation" and mine[0]["formation_error_mean_mean"] < 2.0
    assert batched[0]["formation_error_mean_mean"] == pytest.approx(mine[0]["formation_error_mean_mean"],
                                                                    rel=1e-3)
    assert rows[0]["policy"] == "FollowBatched + shield"
    assert rows[0]["per_seed"] == batched[0]["per_seed"]  # "no two vehicles come within 6 m"
