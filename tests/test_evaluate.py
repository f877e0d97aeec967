"""baselines.evaluation.evaluate end to end on a tiny grid (2 seeds, short episodes), and its pieces."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from baselines.evaluation.plots import summarize
from baselines.evaluation.evaluate import (METRICS, CommSetting, PolicySpec, build_cell_policy, comm_settings,
                                consensus_margin, evaluate, main, resolve_policies, run_cell,
                                with_learned_planners)
from uuv_env.env import make_config

TINY = {"max_cycles": 40}


def test_tiny_grid_end_to_end_has_every_metric_for_every_policy(tmp_path):
    """Catches a broken evaluation pipeline: a missing output file or plot, a (scenario, comm,
    policy) cell missing from the table, a metric column absent or NaN where it must be finite
    (error, collisions, separation, effort), or CSV/markdown that disagree with the rows."""
    out = tmp_path / "eval"
    res = main(["--scenarios", "keep-v0", "--policies", "random", "consensus", "--seeds", "2",
                "--delays", "none", "1.5margin", "--set", "max_cycles=40", "--out", str(out),
                "--no-progress"])
    assert {(r["comm"].partition("=")[0], r["policy"]) for r in res.rows} == \
        {(c, p) for c in ("none", "1.5margin") for p in ("random", "consensus")}
    for r in res.rows:
        assert r["episodes"] == 2
        for key in METRICS:
            assert {f"{key}_mean", f"{key}_ci95", f"{key}_n"} <= set(r), key
        for key in ("formation_error_mean", "formation_error_final", "collisions",
                    "min_separation", "control_effort", "formed"):
            assert math.isfinite(r[f"{key}_mean"]) and r[f"{key}_n"] == 2, (r["policy"], key)
        assert 0.0 <= r["control_effort_mean"] <= 2.0
    for name in ("results.csv", "results.md", "episodes.json", "trajectories_keep-v0.png",
                 "formation_error_keep-v0.png", "metrics_vs_delay_keep-v0.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    with open(out / "results.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(res.rows) and all(f"{k}_mean" in table[0] for k in METRICS)
    md = (out / "results.md").read_text()
    assert all(title in md for title in METRICS.values()) and md.count("`consensus`") == 2
    # the consensus controller must beat random actions on formation error
    err = {(r["comm"], r["policy"]): r["formation_error_mean_mean"] for r in res.rows}
    assert err[("none", "consensus")] < err[("none", "random")]


def test_policies_see_identical_initial_states(tmp_path):
    """Catches cells that do not share episodes: every policy and comm setting must start from
    the same initial positions for the same seeds (else the comparison is not paired)."""
    seeds = [5, 6]
    starts = []
    for spec in (PolicySpec("random", "random"), PolicySpec("consensus", "consensus")):
        for comm in comm_settings("keep-v0", ["none", "default"], [0.0, 0.3], TINY):
            cell = run_cell(spec, "keep-v0", comm, seeds, TINY)
            starts.append(cell.trajectory[0])
    assert all(np.array_equal(s, starts[0]) for s in starts)


def test_comm_settings_and_margin():
    """Catches a wrong communication grid: 'none' must switch delays off, 'default' must be the
    scenario's own setting, '1.5margin' a constant delay whose effective value is 1.5 x the
    consensus margin (within half a control period), a number
    a constant delay in seconds, and each packet loss must be applied."""
    tau = consensus_margin(make_config("keep-v0"))
    assert 0.0 < tau < 5.0
    grid = {c.name.partition("=")[0]: c for c in comm_settings("keep-v0", ["none", "default",
                                                                           "1.5margin", "0.4"], [0.0])}
    assert dict(grid["none"].overrides)["delay"] == "none" and grid["none"].max_delay_s == 0.0
    dflt = make_config("keep-v0")
    assert grid["default"].max_delay_s == pytest.approx(dflt.max_delay)
    from baselines.scripted.consensus import effective_delay

    eff = effective_delay(make_config("keep-v0", **dict(grid["1.5margin"].overrides)))
    assert abs(eff - 1.5 * tau) <= 0.05 + 1e-9
    assert grid["0.4s"].max_delay_s == pytest.approx(0.4)
    assert grid["1.5margin"].name == f"1.5margin={eff:.3f}s"  # the label states the seconds
    lossy = comm_settings("keep-v0", ["none"], [0.0, 0.2])
    assert [c.loss for c in lossy] == [0.0, 0.2] and lossy[1].name == "none+loss0.2"


def test_summary_statistics_are_t_based():
    """Catches a normal-approximation or population-std CI (too narrow for 20 seeds) and NaN
    values (unformed episodes) leaking into means."""
    x = np.array([1.0, 2.0, 3.0, np.nan])
    m, h, n = summarize(x)
    assert (m, n) == (2.0, 3)
    assert h == pytest.approx(4.302652729911275 * 1.0 / math.sqrt(3))  # t(0.975, 2) * s / sqrt(n)
    assert summarize(np.array([np.nan]))[2] == 0 and math.isnan(summarize(np.array([4.0]))[1])


def test_policy_resolution_and_skips(tmp_path):
    """Catches bad policy parsing: planner variants must carry the planner override, a missing
    models directory must be a note (not a crash), and an unknown name must raise."""
    specs, notes = resolve_policies(["random", "consensus:iaco", "models"], ["keep-v0"],
                                    models_dir=tmp_path)
    assert [s.kind for s in specs] == ["random", "consensus"] and specs[1].planner == "iaco"
    assert any("no SB3 models" in n for n in notes)
    with pytest.raises(ValueError, match="not random"):
        resolve_policies(["no-such-policy"], ["keep-v0"])
    res = evaluate(["keep-v0"], ["consensus", "consensus:iaco"], [0], ["none"], overrides=TINY,
                   out=None, progress=False)
    assert [r["policy"] for r in res.rows] == ["consensus"]  # keep-v0 never plans
    assert any("never plans" in n for n in res.notes)


def test_planner_mode_writes_json_and_markdown(tmp_path):
    """Catches a broken planner measurement: planner mode must run consensus with each planner
    in the scenario and write JSON and markdown with the reform path and time per planner."""
    stem = tmp_path / "eval_planners"
    main(["--planners", "exact", "greedy", "--scenarios", "reform-v0", "--seeds", "2",
          "--set", "max_cycles=30", "--out", str(tmp_path / "out"), "--planner-out", str(stem),
          "--no-plots", "--no-progress"])
    data = json.loads(stem.with_suffix(".json").read_text())
    assert [r["policy"] for r in data["rows"]] == ["consensus:exact", "consensus:greedy"]
    assert all("reform_path_length_mean" in r and "reform_time_mean" in r for r in data["rows"])
    assert "consensus:greedy" in stem.with_suffix(".md").read_text()


def test_sb3_model_is_evaluated_with_its_config(tmp_path):
    """Catches an SB3 wrapper that ignores the saved VecNormalize statistics or config (the
    model trains in accel mode), mis-shapes (B*N, D) observations, a models/ directory that
    is not discovered for its scenario, or a checkpoint of a running training that cannot be
    evaluated."""
    pytest.importorskip("stable_baselines3")
    from baselines.learning.train import main as train_main

    run = tmp_path / "models" / "keep-v0" / "ppo"
    train_main(["--scenario", "keep-v0", "--timesteps", "300", "--seed", "0", "--out", str(run),
                "--set", "max_cycles=20", "--num-envs", "2", "--n-steps", "16", "--batch-size",
                "144", "--n-epochs", "1", "--net-arch", "16", "--threads", "1", "--no-progress-bar"])
    specs, notes = resolve_policies(["models"], ["keep-v0"], models_dir=tmp_path / "models")
    assert len(specs) == 1 and specs[0].kind == "sb3" and specs[0].scenario == "keep-v0"
    comm = CommSetting("none", (("delay", "none"),), 0.0, 0.0)
    policy, config = build_cell_policy(specs[0], "keep-v0", comm, TINY)
    assert config.action_mode == "accel" and config.max_cycles == 40 and config.delay == "none"
    assert policy.vecnormalize is not None
    cell = run_cell(specs[0], "keep-v0", comm, [0, 1], TINY)
    assert cell.formation_error.shape == (40, 2)
    assert np.all(np.isfinite(cell.episodes["formation_error_mean"]))
    # a checkpoint of a run (still training) is a policy too, with the run's config
    ckpt = sorted((run / "checkpoints").glob("step_*"))[-1]
    (spec,), _ = resolve_policies([str(ckpt)], ["keep-v0"])
    assert spec.scenario == "keep-v0" and "@" in spec.label
    policy, config = build_cell_policy(spec, "keep-v0", comm, TINY)
    assert config.action_mode == "accel" and policy.vecnormalize is not None
    assert np.isfinite(run_cell(spec, "keep-v0", comm, [0], TINY).episodes["control_effort"]).all()


def test_reset_planner_shares_the_reset_plan():
    """Catches planner-mode cells in obstacle-v0 that differ before the reform trigger: with
    ``reset_planner="exact"`` every planner must start from the exact reset assignment, so only
    the trigger's plan differs (without it, "fixed" plans the reset differently)."""
    comm = comm_settings("obstacle-v0", ["default"], [0.0])[0]
    short = {"max_cycles": 5}

    def slots(planner: str, reset: str | None) -> np.ndarray:
        spec = PolicySpec(f"consensus:{planner}", "consensus", planner=planner)
        return run_cell(spec, "obstacle-v0", comm, [0, 1], short, reset_planner=reset).slots

    exact = slots("exact", None)
    assert np.allclose(slots("fixed", "exact"), exact)
    assert not np.allclose(slots("fixed", None), exact)


def test_cli_forwards_evaluate(tmp_path, capsys):
    """Catches a broken ``uuv-env evaluate`` entry point (not forwarded to baselines.evaluation.evaluate,
    or a non-integer exit status from the returned results), a printed table wider than 120
    columns, and reform metrics printed for a scenario that never re-forms."""
    from baselines.cli import main as cli_main

    out = tmp_path / "cli"
    assert cli_main(["evaluate", "--scenarios", "keep-v0", "reform-v0", "--policies", "random",
                     "consensus", "--seeds", "2", "--delays", "none", "1.5margin", "--set",
                     "max_cycles=60", "--out", str(out), "--no-plots", "--no-progress"]) == 0
    with open(out / "results.csv") as f:  # the CSV keeps the value: consensus forms in 6 s
        csv_rows = [r for r in csv.DictReader(f) if r["scenario"] == "keep-v0"]
    assert any(math.isfinite(float(r["reform_path_length_mean"])) for r in csv_rows)
    printed = capsys.readouterr().out
    assert max(len(line) for line in printed.splitlines()) <= 120
    keep, reform = printed.split("\nreform-v0")
    rows = [line.split() for line in keep.splitlines() if line.startswith(("none ", "1.5margin "))]
    assert len(rows) == 4 and all(r[-3:-1] == ["-", "-"] for r in rows)
    assert str(out / "results.md") in printed and "formation error, mean (m)" not in printed
    md = (out / "results.md").read_text()
    assert "reform path, world (m)" in md and "control effort" in md


def test_consensus_is_the_scripted_baseline_everywhere():
    """Catches the evaluation's "consensus" drifting from the CLI's make_policy("consensus"):
    both must be the consensus controller with avoidance; "consensus-bare" drops avoidance."""
    from baselines.evaluation.evaluate import resolve_policies

    specs, _ = resolve_policies(["consensus", "scripted:iaco", "consensus-bare"], ["reform-v0"])
    assert [s.kind for s in specs] == ["consensus", "consensus", "consensus-bare"]
    assert specs[1].planner == "iaco"


def test_learned_planners_run_each_model_per_planner_with_its_budget():
    """Catches a learned row that ignores the planner it is labelled with (the slots it is scored
    against must come from that planner: keep-slots plans cost more than IACO's on reform-v1),
    a missing training budget, planner variants repeated where the scenario never plans, and an
    unknown planner that is not named in the error."""
    models = Path(__file__).resolve().parents[1] / "models"
    res = evaluate(["reform-v1", "keep-v1"], ["models"], [1000], ["default"],
                   overrides=dict(max_cycles=20), out=None, progress=False, models_dir=models,
                   learned_planners=["iaco", "fixed"])
    rows = {r["policy"]: r for r in res.rows}
    reform = [p for p in rows if "reform-v1" in p]
    assert sorted(p.rsplit(" ", 1)[1] for p in reform) == ["[fixed]", "[iaco]"]
    by = {p.rsplit("[", 1)[1].rstrip("]"): rows[p] for p in reform}
    assert by["fixed"]["planned_cost_mean"] > by["iaco"]["planned_cost_mean"]
    assert all(r["learning_budget"].startswith("ppo ") and "M steps" in r["learning_budget"]
               for r in res.rows)
    assert [p for p in rows if "keep-v1" in p] == ["ppo:models/keep-v1 [iaco]"]
    kept = "keep-v1 never plans: ppo:models/keep-v1 [fixed] = ppo:models/keep-v1 [iaco], not repeated"
    assert kept in res.notes
    with pytest.raises(ValueError, match="learned_planners: 'nope'"):
        with_learned_planners(resolve_policies(["models"], ["keep-v1"], models)[0], ["nope"])


def test_pinning_baseline_is_a_grid_policy_and_beats_coupled_consensus_on_keep_v1():
    """Catches the leaders-only pinning baseline not reachable by name (``make_policy`` and the
    grid's ``pinning[:PLANNER]``), built with the wrong gains, or coupled after all: on keep-v1
    it must hold the formation tighter than the coupled consensus law, which waits for the
    leaders' slow common mode to spread through the follower links."""
    from baselines.scripted.registry import make_policy
    from baselines.scripted.slow_link import SlowLinkConsensus

    cfg = make_config("keep-v1")
    pol = make_policy("pinning", cfg)
    assert isinstance(pol, SlowLinkConsensus) and pol.coupling == 0.0
    res = evaluate(["keep-v1"], ["consensus", "pinning"], [1000, 1001], ["default"],
                   overrides=dict(max_cycles=600), out=None, progress=False)
    err = {r["policy"]: r["formation_error_mean_mean"] for r in res.rows}
    assert err["pinning"] < 0.6 * err["consensus"]
