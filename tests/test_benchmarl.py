"""BenchMARL tasks (uuv_env.integrations.benchmarl; extra ``benchmarl``)."""

from __future__ import annotations

import pytest

pytest.importorskip("benchmarl", reason="BenchMARL is optional: pip install -e '.[benchmarl]' "
                    "(it pins torchrl < 0.12, so it cannot share a venv with the torchrl extra)")

import torch

from uuv_env import list_scenarios
from uuv_env.integrations.batched import UUVBatchedEnv
from uuv_env.integrations.benchmarl import (
    FormationErrorLog,
    UUVTask,
    make_experiment,
)


@pytest.mark.parametrize("member", list(UUVTask))
def test_every_member_names_its_scenario(member):
    """Catches a member mapped to the wrong scenario; until a scenario exists its task must
    fail with the scenario's name, not later inside BenchMARL."""
    scenario = member.name.lower().replace("_", "-")
    if scenario in list_scenarios():
        task = member.get_task({"max_cycles": 20, "batched": False, "scale_observations": False})
        assert task.scenario == scenario and task.max_steps(None) == 20
        env = task.get_env_fun(1, True, 0, "cpu")()
        assert task.state_spec(env) is not None and list(task.group_map(env)) == ["uuv"]
        assert task.supports_continuous_actions() and not task.supports_discrete_actions()
    else:
        with pytest.raises(Exception, match=scenario):
            member.get_task()


def test_batched_task_gives_one_environment_specs():
    """Catches the vectorised env's batch dimension leaking into the specs BenchMARL builds its
    networks from, and max_steps counting control periods instead of decisions."""
    task = UUVTask.KEEP_V1.get_task({"max_cycles": 20, "decision_period": 0.5})
    assert task.max_steps(None) == 4
    env = task.get_env_fun(3, True, 0, "cpu")()
    assert isinstance(env, UUVBatchedEnv) and env.batch_size == torch.Size([3]) and env.scale_observations
    n, d = env.num_vehicles, env.core.layout.size
    assert task.observation_spec(env)["uuv", "observation"].shape == (n, d)
    assert task.action_spec(env)["uuv", "action"].shape == (n, 2)
    assert task.state_spec(env)["state"].shape == (9 * n + 2,)
    assert task.info_spec(env)["uuv", "info", "formation_error"].shape == (n,)
    assert task.action_mask_spec(env) is None


def test_bad_task_options_are_named():
    with pytest.raises(ValueError, match="scale_observations=True needs batched=True"):
        UUVTask.KEEP_V1.get_task({"batched": False})
    with pytest.raises(TypeError, match="batched='yes'"):
        UUVTask.KEEP_V1.get_task({"batched": "yes"})


def test_experiment_options_reach_benchmarl(tmp_path):
    """Catches std_init, num_cells or normalize_advantage silently not applied."""
    exp = make_experiment("keep-v0", "ippo", iterations=1, frames_per_batch=20, envs_per_worker=2,
                          std_init=0.2, num_cells=[16], normalize_advantage=True, minibatch_size=10,
                          epochs=2, save_folder=str(tmp_path), max_cycles=10)
    assert exp.algorithm_config.scale_mapping == "biased_softplus_0.2"
    assert exp.model_config.num_cells == [16] and exp.critic_model_config.num_cells == [16]
    assert all(loss.normalize_advantage for loss in exp.losses.values())
    assert exp.config.on_policy_minibatch_size == 10 and exp.config.on_policy_n_minibatch_iters == 2
    with pytest.raises(ValueError, match="std_init=0"):
        make_experiment("keep-v0", "mappo", std_init=0)
    with pytest.raises(ValueError, match="num_cells"):
        make_experiment("keep-v0", "mappo", num_cells=[])
    with pytest.raises(ValueError, match="task_options"):
        make_experiment("keep-v0", "mappo", task_options={"bogus": True})


def test_bad_task_config_names_the_field():
    with pytest.raises(ValueError, match="no_such_field"):
        UUVTask.KEEP_V0.get_task({"no_such_field": 1})
    with pytest.raises(ValueError, match="continuous actions only"):
        UUVTask.KEEP_V0.get_task().get_env_fun(1, False, 0, "cpu")


@pytest.mark.slow
@pytest.mark.parametrize("algorithm, batched", [("mappo", True), ("ippo", True), ("masac", True),
                                                ("mappo", False)])
def test_tiny_run_each_algorithm(algorithm, batched, tmp_path):
    """Catches a task BenchMARL cannot train on: one iteration per algorithm, the state
    reaching the centralised critics, the formation error logged from the infos."""
    torch.set_num_threads(1)
    log = FormationErrorLog(verbose=False)
    exp = make_experiment("keep-v0", algorithm, iterations=1, frames_per_batch=120, envs_per_worker=2,
                          task_options={"batched": batched, "scale_observations": batched},
                          save_folder=str(tmp_path), callbacks=[log], max_cycles=30)
    assert exp.state_spec is not None
    exp.run()
    assert exp.n_iters_performed == 1
    assert len(log.history) == 1 and log.history[0] > 0.0 and log.step_history[0] > 0.0


def test_bad_algorithm_is_rejected():
    with pytest.raises(ValueError, match="'qmix' is unknown"):
        make_experiment("keep-v0", "qmix")


def test_core_factory_reaches_the_batched_environments():
    """Catches the task's ``core_factory`` not reaching the vectorised env BenchMARL builds
    (it would silently train on ``make_core``), and a factory accepted where it cannot apply."""
    from uuv_env.decision import make_core

    calls = []

    def factory(config, num_envs):
        calls.append(num_envs)
        return make_core(config, num_envs)

    task = UUVTask.KEEP_V1.get_task({"max_cycles": 20}, core_factory=factory)
    env = task.get_env_fun(3, True, 0, "cpu")()
    assert calls == [3] and env.core.num_envs == 3
    with pytest.raises(ValueError, match="core_factory needs batched=True"):
        UUVTask.KEEP_V1.get_task({"batched": False, "scale_observations": False}, core_factory=factory)


def test_zeroed_residual_actor_is_the_predictor_exactly(tmp_path):
    """Catches the residual MAPPO not starting from the predictor (last layer left random, the
    scale or loss parameters not the zeroed tensors) or the evaluation adapter misreading
    BenchMARL's policy: before any update its episodes must be the predictor's, seed for seed."""
    import functools

    from baselines.learning.recipes import recipe_for
    from baselines.learning.residual import ResidualSpec, make_residual_core
    from benchmarks.marl_benchmarl import DeterministicAction, zero_actor_output
    from benchmarks.marl_torchrl import evaluate

    spec = ResidualSpec("predictor")
    overrides = {**recipe_for("keep-v2").overrides, "max_cycles": 40}
    exp = make_experiment("keep-v2", "mappo", iterations=1, frames_per_batch=20, envs_per_worker=2,
                          minibatch_size=10, epochs=1, std_init=0.2, num_cells=[8],
                          save_folder=str(tmp_path),
                          core_factory=functools.partial(make_residual_core, spec=spec), **overrides)
    zero_actor_output(exp)
    loss_params = exp.losses["uuv"].actor_network_params.flatten_keys()
    last = [v for k, v in loss_params.items() if ".params.2." in k]  # the optimised tensors
    assert len(last) == 2 and all(float(v.detach().abs().sum()) == 0.0 for v in last)
    obs = torch.randn(3, 9, exp.observation_spec["uuv", "observation"].shape[-1])
    assert float(DeterministicAction(exp.policy)(obs)[0].abs().max()) == 0.0
    trained = UUVBatchedEnv("keep-v2", 1, **overrides).config
    out = evaluate(DeterministicAction(exp.policy), trained, spec, [1000, 1001], [1.0], {"max_cycles": 40})
    mine, predictor = out["rows"]
    assert mine["policy"] == "MAPPO residual on predictor" and predictor["policy"] == "predictor"
    torch.testing.assert_close(torch.tensor(mine["per_seed_formation_error_mean"]),
                               torch.tensor(predictor["per_seed_formation_error_mean"]), rtol=1e-7, atol=0.0)


def test_quick_keep_v2_run_is_the_residual_beside_the_predictor(tmp_path):
    """Catches ``marl_runs benchmarl`` on keep-v2 leaving the recipe interface (accel_max 1,
    delays 0-4 s, residual on the predictor) or the per-delay evaluation."""
    import json

    from benchmarks.marl_runs import main

    main(["benchmarl", "--scenario", "keep-v2", "--quick", "--out", str(tmp_path), "--delays", "2"])
    saved = json.loads((tmp_path / "benchmarl_mappo_keep_v2_residual_predictor_quick.json").read_text())
    assert saved["residual"] == {"base": "predictor", "scale": 0.08}
    assert saved["env_overrides"]["delay_range"] == [0.0, 4.0] and saved["env_overrides"]["accel_max"] == 1.0
    rows = saved["evaluation"]["rows"]
    assert [(r["policy"], r["delay"]) for r in rows] == [("MAPPO residual on predictor", "2s"),
                                                         ("predictor", "2s")]
