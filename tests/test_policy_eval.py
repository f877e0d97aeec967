"""evaluate_policy (baselines/evaluation/policy_eval.py): any policy beside the scripted baselines."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from baselines.evaluation.policy_eval import (METRIC_KEYS, REFORM_KEYS, evaluate_policy, format_table,
                                              per_seed_records, to_json)
from baselines.scripted.registry import make_policy
from uuv_env import make_config

SHORT = {"max_cycles": 40}


class Zeros:
    """A user's own policy, PettingZoo style: no BatchPolicy, no config."""

    def __init__(self) -> None:
        self.resets: list[int | None] = []

    def reset(self, seed=None) -> None:
        self.resets.append(seed)

    def act(self, observations):
        return {agent: np.zeros(2, np.float32) for agent in observations}


class DictOnly:
    """A BatchPolicy hidden behind the dict interface (forces the PettingZoo path)."""

    def __init__(self, inner) -> None:
        self.inner = inner

    def reset(self, seed=None) -> None:
        self.inner.reset(seed)

    def act(self, observations):
        return self.inner.act(observations)


def test_a_users_own_policy_runs_beside_the_baselines():
    """Catches the AttributeError a policy object without the batched interface used to raise,
    and rows that do not follow the evaluator's names."""
    me = Zeros()
    rows = evaluate_policy(me, "reform-v1", seeds=[1000, 1001], delays=[None, 0.5], overrides=SHORT)
    assert [(r["comm"], r["policy"]) for r in rows] == [
        (c, p) for c in ("none", "0.5s") for p in ("Zeros", "consensus", "pinning", "predictor")]
    assert me.resets == [1000, 1001, 1000, 1001]
    for r in rows:
        assert r["error"] == "" and r["episodes"] == 2 and r["seeds"] == [1000, 1001]
        for key in METRIC_KEYS + REFORM_KEYS:  # reform-v1 has a reform event
            assert {f"{key}_mean", f"{key}_ci95", f"{key}_n"} <= set(r)
            assert len(r["per_seed"][key]) == 2
    assert rows[0]["control_effort_mean"] == 0.0
    assert rows[0]["realised_delay_s"] == 0.0 and rows[4]["realised_delay_s"] == pytest.approx(0.5)
    m = np.array(rows[1]["per_seed"]["formation_error_mean"])  # Student-t, 1 degree of freedom
    half = 12.706 * m.std(ddof=1) / math.sqrt(2)
    assert rows[1]["formation_error_mean_ci95"] == pytest.approx(half, rel=1e-4)
    assert "`Zeros`" in format_table(rows)


def test_both_paths_run_the_same_episodes():
    """Catches the PettingZoo path (a user's policy) and the batched path (the baselines)
    drawing different episodes for a seed: consensus through either gives the same metrics
    (up to the float32 actions of the dict form)."""
    cfg = make_config("keep-v1", **SHORT)
    rows = evaluate_policy(DictOnly(make_policy("consensus", cfg)), "keep-v1", seeds=[1000, 1001],
                           baselines=("consensus",), config=cfg, overrides=SHORT, label="dict")
    mine, base = rows
    assert mine["policy"] == "dict" and base["policy"] == "consensus"
    for key in ("formation_error_mean", "formation_error_final", "min_separation", "control_effort"):
        np.testing.assert_allclose(mine["per_seed"][key], base["per_seed"][key], rtol=1e-4)


def test_a_baseline_that_fails_gives_an_error_row(monkeypatch):
    """Catches one failing baseline aborting the evaluation; keep-v0 has no reform metrics."""
    from baselines.scripted.base import BatchPolicy
    from baselines.scripted.registry import POLICIES

    class Broken(BatchPolicy):
        def act_batch(self, obs):
            raise ValueError("this law needs a field keep-v0 lacks")

    monkeypatch.setattr(POLICIES, "_entries", dict(POLICIES._entries))
    POLICIES.register("broken", lambda config, seed, **kw: Broken(config.num_vehicles))
    monkeypatch.setattr("baselines.scripted.registry.POLICY_NAMES", (*POLICIES.list(),))
    rows = evaluate_policy(Zeros(), "keep-v0", seeds=[1000], baselines=("broken", "consensus"),
                           overrides=SHORT)
    by = {r["policy"]: r for r in rows}
    assert "lacks" in by["broken"]["error"] and by["broken"]["episodes"] == 0
    assert by["consensus"]["error"] == "" and "reform_time_mean" not in by["consensus"]
    assert "broken (default): ValueError" in format_table(rows)
    with pytest.raises(ValueError, match="not registered"):
        evaluate_policy(Zeros(), "keep-v0", seeds=[1000], baselines=("consensos",))


def test_json_and_per_seed_records(tmp_path):
    """Catches results that cannot be collected: the per-episode records, and a JSON file
    that results_page reads as its cells."""
    from baselines.evaluation.results_page import cell_rows, load_records

    rows = evaluate_policy(Zeros(), "keep-v1", seeds=[1000, 1001], delays=["default"],
                           baselines=("pinning",), overrides=SHORT)
    records = per_seed_records(rows)
    assert [(r["policy"], r["seed"]) for r in records] == [("Zeros", 1000), ("Zeros", 1001),
                                                          ("pinning", 1000), ("pinning", 1001)]
    assert records[3]["formation_error_mean"] == rows[1]["per_seed"]["formation_error_mean"][1]
    path = to_json(rows, tmp_path / "out" / "rows.json")
    data = json.loads(path.read_text())
    assert len(data["rows"]) == 2 and len(data["episodes"]) == 4 and "per_seed" not in data["rows"][0]
    cells = load_records([path])
    assert [(c["policy"], c["seeds"]) for c in cells] == [("Zeros", [1000, 1001]), ("pinning", [1000, 1001])]
    page = cell_rows(cells)
    assert page[1]["formation_error_mean"][0] == pytest.approx(rows[1]["formation_error_mean_mean"])
    assert page[1]["formation_error_mean"][1] == pytest.approx(rows[1]["formation_error_mean_ci95"])


def test_a_loaded_model_runs_on_its_own_config_with_the_cells_delay():
    pytest.importorskip("stable_baselines3")
    import torch

    from baselines.learning.loaded import load_policy

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        policy = load_policy("models/keep-v1")
        rows = evaluate_policy(policy, seeds=[1000], delays=[1.0], baselines=("consensus",),
                               overrides={"max_cycles": 50})
    finally:
        torch.set_num_threads(threads)
    assert rows[0]["policy"] == "PPO (keep-v1)" and rows[0]["scenario"] == "keep-v1"
    assert rows[0]["realised_delay_s"] == pytest.approx(1.0) and rows[0]["comm"] == "1s"
    assert rows[0]["formation_error_mean_n"] == 1
    assert policy.config == load_policy("models/keep-v1").config  # not left on the cell's config
    with pytest.raises(ValueError, match="keep-v1"):
        evaluate_policy(policy, "obstacle-v1", seeds=[1000])


def test_bad_delay_and_missing_scenario_raise():
    with pytest.raises(ValueError, match="scenario="):
        evaluate_policy(Zeros(), seeds=[0])
    with pytest.raises(ValueError, match="delay"):
        evaluate_policy(Zeros(), "keep-v1", seeds=[0], delays=[-1.0])
