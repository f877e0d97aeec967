"""Large teams: keep-large-v1 at N = 50 and 100, the scripted baseline on k-nearest-neighbour
observations, formation shapes for any N, and the torch thread setting (baselines/learning/threads.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from baselines.scripted.registry import scripted_policy
from baselines.scripted.base import run_batched
from baselines.learning.threads import set_torch_threads, threads_from_command_line
from uuv_env.config import MAX_VEHICLES
from uuv_env.core import Core
from uuv_env.env import make_config
from uuv_env.shapes import make_shape, min_slot_spacing


def _scripted(cfg):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the delay-margin warning of the tuned gains
        return scripted_policy(cfg)


@pytest.mark.parametrize("n", [50, 100])
def test_keep_large_holds_the_grid_with_the_scripted_baseline(n):
    """Catches a large-team scenario that starts in collision, produces NaN, or that the
    k-neighbour baseline cannot hold (first 30 s: straight, then into the first turn)."""
    cfg = make_config("keep-large-v1", num_vehicles=n, action_mode="accel")
    assert cfg.max_neighbours == 8 and cfg.num_vehicles == n
    core = Core(cfg, 1)
    obs = core.reset([0])
    assert obs.shape == (1, n, core.layout.size) and np.isfinite(obs).all()
    xy = core.state.phys[:2, 0].T
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    assert d[~np.eye(n, dtype=bool)].min() > cfg.collision_distance
    run = run_batched(_scripted(cfg), core, [0], max_steps=300)
    assert not run.terminated.any()
    assert run.summary["collisions"][0] == 0
    late = run.formation_error[150:]  # the start is ~1.4 m RMS (1 m per axis of scatter)
    assert np.nanmax(late) < 1.0 and late[-1, 0] < run.formation_error[0, 0], np.nanmax(late)


def test_k8_baseline_holds_keep_v1_with_27_vehicles():
    """Catches a consensus law that misreads the k-neighbour blocks (wrong adjacency or own
    history per block): with 27 vehicles and k = 8 it holds keep-v1's wedge on the straight
    leg. (Through keep-v1's 0.02 rad/s turns a 27-vehicle wedge's outer slots would need more
    than the vehicle's 2 m/s, with any observation; keep-large-v1 is the large-team task.)"""
    cfg = make_config("keep-v1", num_vehicles=27, max_neighbours=8, action_mode="accel")
    run = run_batched(_scripted(cfg), cfg, [0, 1], max_steps=140)
    assert (run.summary["collisions"] == 0).all()
    assert np.nanmax(run.formation_error[-1]) < 1.0, run.formation_error[-1]


def test_k8_baseline_holds_keep_large_with_27_vehicles_through_a_turn():
    """Catches a k-neighbour baseline that drifts in turns (60 s: straight and the first turn)."""
    cfg = make_config("keep-large-v1", num_vehicles=27, action_mode="accel")
    run = run_batched(_scripted(cfg), cfg, [0, 1], max_steps=600)
    assert (run.summary["collisions"] == 0).all()
    assert np.nanmax(run.formation_error[150:]) < 1.0, np.nanmax(run.formation_error[150:])


def _rollout_obs(cfg, steps=30):
    core = Core(cfg, 2)
    obs = core.reset([3, 5])
    pol = _scripted(cfg)
    pol.reset([3, 5])
    for _ in range(steps):
        obs = core.step(pol.act_batch(obs)).obs
    return core, obs


def test_consensus_acts_the_same_on_full_and_k_at_least_n_minus_1():
    """Catches a baseline that reads the neighbour blocks by position instead of by vehicle id
    (the same information in distance order must give the same actions)."""
    base = make_config("keep-v1", topology="range", comm_range=25.0, action_mode="accel")
    near = base.with_overrides(max_neighbours=20)
    _, of = _rollout_obs(base)
    _, on = _rollout_obs(near)
    a_full = _scripted(base).act_batch(of)
    a_near = _scripted(near).act_batch(on)
    np.testing.assert_allclose(a_near, a_full, rtol=0, atol=1e-9)


def test_consensus_does_not_depend_on_the_block_order():
    """Catches a law that uses a block's place (the full layout's index order) as its identity
    (the weight a_ij of another vehicle): shuffling the k blocks of every vehicle of a weighted
    graph leaves the actions unchanged."""
    rng = np.random.default_rng(1)
    w = rng.choice([0.0, 0.5, 1.0, 2.0], size=(16, 16))
    w = np.triu(w, 1) + np.triu(w, 1).T  # weighted, symmetric: the identity decides a_ij
    cfg = make_config("keep-v1", num_vehicles=16, max_neighbours=6, topology="given",
                      adjacency=tuple(map(tuple, w)), action_mode="accel")
    core, obs = _rollout_obs(cfg)
    lay = core.layout
    blocks = obs[..., lay.neighbour_start:lay.obstacle_start].reshape(obs.shape[:2] + (6, -1))
    shuffled = obs.copy()
    perm = np.random.default_rng(0).permutation(6)
    shuffled[..., lay.neighbour_start:lay.obstacle_start] = blocks[..., perm, :].reshape(obs.shape[:2] + (-1,))
    pa, pb = _scripted(cfg), _scripted(cfg)
    np.testing.assert_allclose(pb.act_batch(shuffled), pa.act_batch(obs), rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["grid", "line_abreast", "column", "wedge", "circle", "triangle"])
def test_shapes_exist_for_every_team_size(name):
    """Catches a shape that breaks for some N up to MAX_VEHICLES (wrong count, not centred,
    slots closer than the spacing)."""
    for n in (2, 3, 27, 50, 99, 100, 243, MAX_VEHICLES):
        s = make_shape(name, n, 8.0)
        assert s.shape == (n, 2)
        assert abs(min_slot_spacing(s) - 8.0) < 1e-9
        assert np.abs(s.mean(axis=0)).max() < 1e-9


def test_torch_threads_are_set_and_bad_counts_rejected():
    """Catches a thread setting that is ignored, or a negative count accepted."""
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    try:
        assert set_torch_threads(1) == 1 and torch.get_num_threads() == 1
        assert set_torch_threads(0) == 1  # 0 leaves the current setting
    finally:
        torch.set_num_threads(before)
    with pytest.raises(ValueError, match="threads=-1"):
        set_torch_threads(-1)
    with pytest.raises(SystemExit, match="--threads"):
        threads_from_command_line(-2)


def test_evaluate_parser_defaults_to_one_thread():
    """Catches evaluation running on torch's default thread pool."""
    from baselines.evaluation.evaluate import build_parser

    assert build_parser().parse_args([]).threads == 1
    assert build_parser().parse_args(["--threads", "3"]).threads == 3
