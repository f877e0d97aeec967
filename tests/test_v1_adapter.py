"""The v2 models on v1 (baselines/learning/v1_adapter.py): the broadcast plan added to the v1
observation, the residual's base on the raw v1 one, and clear refusals."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.evaluation.policy_eval import evaluate_policy
from baselines.learning.v1_adapter import V1AdaptedPolicy, V1PlanView, load_on_v1
from baselines.scripted.base import run_batched
from baselines.scripted.registry import make_policy
from tests.test_loaded_policy import _one_thread  # noqa: F401  (autouse: one torch thread, no warnings)
from uuv_env.core import Core
from uuv_env.observations import ObservationLayout
from uuv_env.plan_view import NEIGHBOUR_PLAN_FIELDS

PLAN_WIDTH = sum(w for _, w in NEIGHBOUR_PLAN_FIELDS)


@pytest.fixture(scope="module")
def keep() -> V1AdaptedPolicy:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_on_v1("models/keep-v2")


def _plan_block(layout: ObservationLayout, obs: np.ndarray) -> np.ndarray:
    """The plan fields (B, N, k, 6) of observations in a layout with ``plan``."""
    blocks = obs[..., layout.neighbour_start:layout.obstacle_start]
    blocks = blocks.reshape(obs.shape[:-1] + (layout.num_neighbours, layout.neighbour_size))
    p = layout.neighbour["plan_heading"].start
    return blocks[..., p:p + PLAN_WIDTH]


def _twin_run(config, seeds, steps: int):
    """Observations of ``config`` and of the same config with ``plan_source="messages"`` (the
    env's own broadcast fields on the v1 reference), stepped with the same pinning actions."""
    v1 = Core(config, num_envs=len(seeds))
    v2 = Core(config.with_overrides(plan_source="messages"), num_envs=len(seeds))
    law = make_policy("pinning", config)
    a, b = v1.reset(seeds), v2.reset(seeds)
    law.reset(seeds)
    out = [(a, b)]
    for _ in range(steps):
        act = law.act_batch(a)
        a, b = v1.step(act).obs, v2.step(act).obs
        out.append((a, b))
    return out


def test_the_config_is_keep_v1_with_the_models_action_setting(keep):
    cfg = keep.config
    assert cfg.scenario == "keep-v1" and cfg.plan_source == "current" and cfg.ranging_time == "receive"
    assert cfg.action_mode == "accel" and cfg.accel_max == keep.trained_config.accel_max
    assert cfg.decision_steps == 1 and keep.decision_steps == keep.trained_config.decision_steps
    assert "on v1" in keep.label


def test_view_gives_the_v2_width_and_copies_every_v1_field(keep):
    view = V1PlanView(keep.config.with_overrides(delay="constant", delay_time=1.0))
    obs = Core(view.config, num_envs=2).reset([1000, 1001])
    out = view(obs)
    width = keep.model.observation_space.shape[0]
    assert obs.shape[-1] == 154 and out.shape == obs.shape[:2] + (width,) and width == 202
    src, dst = view.source, view.target
    np.testing.assert_array_equal(out[..., :src.own_size], obs[..., :src.own_size])
    np.testing.assert_array_equal(out[..., dst.obstacle_start:], obs[..., src.obstacle_start:])
    for name, _ in src.neighbour_fields:
        np.testing.assert_array_equal(dst.neighbours(out, name), src.neighbours(obs, name))


def test_plan_fields_are_the_envs_broadcast_at_the_send_time(keep):
    """Against the env's own ``plan_source="messages"`` observation of the same episodes, and
    against the reference at ``t - age`` directly."""
    config = keep.config.with_overrides(delay="constant", delay_time=2.0, max_cycles=300)
    view = V1PlanView(config)
    lay1, lay2 = view.source, view.target
    leaders = np.zeros(config.num_vehicles, bool)
    leaders[list(config.pinned_indices)] = True
    ids = lay1.neighbour_ids(np.zeros((1, config.num_vehicles, lay1.size)))[0]
    checked = 0
    for k, (a, b) in enumerate(_twin_run(config, [1000, 1003], 260)):
        got = _plan_block(lay2, view(a))
        np.testing.assert_allclose(got, _plan_block(lay2, b), atol=2e-6)
        assert np.all(got[:, ~leaders[ids]] == 0.0)  # followers' blocks: zeros, invalid
        assert np.all(got[:, leaders[ids], 5] == 1.0)
        if k % 50 == 10:  # one leader block by hand: vehicle 4 hears leader 0 (block 0)
            age = lay1.neighbours(a, "age")[0, 4, 0, 0]
            send = (k - round(float(age) / config.control_period)) * config.control_period
            ref = view.references.base(np.array([send]))
            psi = np.arctan2(a[0, 4, 1], a[0, 4, 0])
            want = [np.cos(ref.heading[0] - psi), np.sin(ref.heading[0] - psi),
                    np.hypot(*ref.velocity[0]), ref.omega[0], 0.0, 1.0]
            np.testing.assert_allclose(got[0, 4, 0], want, atol=2e-6)
            checked += 1
    assert checked == 6


def test_the_turn_shows_in_the_broadcast_late_by_the_delay(keep):
    """keep-v1 turns at 0.02 rad/s from a known time: the broadcast turn rate a follower sees
    from a leader lags the reference by the message's age."""
    config = keep.config.with_overrides(delay="constant", delay_time=2.0)
    view = V1PlanView(config)
    ref = view.references.base(np.arange(0.0, 90.0, config.control_period))
    start = int(np.flatnonzero(ref.omega != 0.0)[0])
    seen = None
    for k, (a, _) in enumerate(_twin_run(config.with_overrides(max_cycles=start + 60), [1000],
                                         start + 50)):
        rate = _plan_block(view.target, view(a))[0, 4, 0, 3]
        if seen is None and rate != 0.0:
            seen = k
    age = float(view.source.neighbours(a, "age")[0, 4, 0, 0])
    assert seen == start + round(age / config.control_period)


def test_zero_learned_action_is_the_predictor_on_v1_bit_for_bit(keep):
    policy = keep.with_overrides(delay="constant", delay_time=1.0, max_cycles=120)
    policy.bind(policy.config)
    policy.gain = 0.0  # the base alone: the learned part still runs on the adapted observation
    ours = run_batched(policy, policy.config, [1000, 1001])
    theirs = run_batched(make_policy("predictor", policy.config), policy.config, [1000, 1001])
    for key in ("formation_error_mean", "formation_error", "min_separation_episode"):
        np.testing.assert_array_equal(ours.summary[key], theirs.summary[key])


def test_runs_through_run_batched_and_evaluate_policy(keep):
    short = keep.with_overrides(max_cycles=80)
    run = run_batched(short, short.config, [1000])
    assert np.isfinite(run.summary["formation_error_mean"]).all()
    rows = evaluate_policy(keep, "keep-v1", seeds=[1000, 1001], delays=[None, 1.0],
                           baselines=("pinning",), overrides={"max_cycles": 80})
    assert [r["policy"] for r in rows] == [keep.label, "pinning"] * 2
    assert all(not r["error"] and r["episodes"] == 2 and np.isfinite(r["formation_error_mean_mean"])
               for r in rows)
    assert keep.config.scenario == "keep-v1" and keep.config.max_cycles == 900  # bound back


class _DictOnly:
    """The policy's dict form alone: ``evaluate_policy`` runs it through the PettingZoo env."""

    def __init__(self, policy: V1AdaptedPolicy) -> None:
        self.policy, self.config = policy, policy.config

    def reset(self, seed=None) -> None:
        self.policy.reset(seed)

    def act(self, obs: dict) -> dict:
        return self.policy.act(obs)


def test_the_pettingzoo_env_follows_run_batched(keep):
    """The dict form (one environment per episode) keeps the view's clock as the batched form."""
    policy = keep.with_overrides(delay="constant", delay_time=1.0, max_cycles=60)
    cell = dict(seeds=[1002, 1003], delays=[1.0], baselines=(), overrides={"max_cycles": 60})
    batched = evaluate_policy(policy, "keep-v1", **cell)[0]["per_seed"]
    single = evaluate_policy(_DictOnly(policy), "keep-v1", **cell)[0]["per_seed"]
    np.testing.assert_allclose(single["formation_error_mean"], batched["formation_error_mean"],
                               atol=1e-4)


def test_load_policy_names_the_adapter_when_it_refuses_a_v2_model_on_v1(keep):
    from baselines.learning.loaded import load_policy

    with pytest.raises(ValueError, match=r"\(202,\) values, the config gives \(154,\).*load_on_v1"):
        load_policy("models/keep-v2", config=keep.config)


def test_with_overrides_keeps_the_adapter(keep):
    other = keep.with_overrides(delay_time=0.5)
    assert isinstance(other, V1AdaptedPolicy) and other.config.delay_time == 0.5
    assert other.label == keep.label


@pytest.mark.parametrize("scenario, field, value, expected", [
    ("keep-v0", "reference_access", "'all'", "'pinned'"),
    ("keep-v2", "plan_source", "'messages'", "'current'"),
])
def test_a_scenario_that_is_not_v1_is_refused_by_field(scenario, field, value, expected):
    with pytest.raises(ValueError, match=f"{scenario}: {field}={value}, expected {expected}"):
        load_on_v1("models/keep-v2", scenario=scenario)


def test_a_model_that_is_not_v2_is_refused():
    with pytest.raises(ValueError, match=r"plan_source='current' in its config, expected 'messages'"):
        load_on_v1("models/keep-v1", scenario="keep-v1")


def test_a_v2_scenario_name_is_needed_for_the_default(keep):
    from baselines.learning.v1_adapter import _v1_name

    assert _v1_name("obstacle-v2") == "obstacle-v1"
    with pytest.raises(ValueError, match=r"scenario='keep-v1': expected a '\*-v2' scenario"):
        _v1_name("keep-v1")


def test_the_view_refuses_an_observation_of_another_width(keep):
    view = V1PlanView(keep.config)
    with pytest.raises(ValueError, match="observations of 202 values, expected 154"):
        view(np.zeros((1, 9, 202), np.float32))
