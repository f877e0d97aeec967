"""Obstacle and vehicle-vehicle avoidance of the scripted policy."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.scripted.avoidance import ObstacleAvoidance, clearance_profile, soft_positive
from baselines.scripted.registry import scripted_policy
from baselines.scripted.consensus import ConsensusPolicy
from baselines.scripted.base import WorldObservation, run_batched
from uuv_env.env import make_config
from uuv_env.scenarios import get_scenario


def _world(error, slot_velocity, obstacles=(), neighbours=(), velocity=(1.2, 0.0)) -> WorldObservation:
    """One vehicle heading +x (B = N = 1 plus the given neighbours), hand-built observation."""
    z2, z1 = np.zeros((1, 1, 2)), np.zeros((1, 1))
    k = len(obstacles)
    ob = np.array(obstacles, float).reshape(k, 3)
    nb = np.array(neighbours, float).reshape(len(neighbours), 4)
    m = len(neighbours)
    return WorldObservation(
        heading=np.array([[[1.0, 0.0]]]), u=z1 + velocity[0], v=z1, r=z1,
        velocity=np.array([[velocity]], float), error=np.array([[error]], float),
        error_rate=z2, slot_velocity=np.array([[slot_velocity]], float), slot_acceleration=z2,
        pinned=z1 + 1, nb_position=nb[None, None, :, :2], nb_velocity=nb[None, None, :, 2:],
        nb_error=np.zeros((1, 1, m, 2)), nb_error_rate=np.zeros((1, 1, m, 2)),
        nb_age=np.zeros((1, 1, m)), nb_link=np.ones((1, 1, m)),
        ob_position=ob[None, None, :, :2], ob_radius=ob[None, None, :, 2],
        ob_present=np.ones((1, 1, k)))


def test_clearance_profile_covers_the_obstacle_and_has_right_derivatives():
    """Catches a profile that cuts into the inflated obstacle or wrong derivatives (the shift's
    feed-forward would then be wrong): c(x) >= sqrt(R^2 - x^2) on |x| < R, and dc, d2c match
    finite differences."""
    radius = 15.0
    x = np.linspace(-0.999 * radius, 0.999 * radius, 401)
    for reach in (2.0, 3.0, 4.0):
        c, _, _ = clearance_profile(x, radius, reach)
        assert np.all(c >= np.sqrt(radius ** 2 - x ** 2) - 1e-9)
    xs = np.linspace(-55.0, 55.0, 97)
    h = 1e-4
    c, dc, ddc = clearance_profile(xs, radius, 4.0)
    cp, cm = clearance_profile(xs + h, radius, 4.0)[0], clearance_profile(xs - h, radius, 4.0)[0]
    assert np.allclose(dc, (cp - cm) / (2 * h), atol=1e-6)
    assert np.allclose(ddc, (cp - 2 * c + cm) / h ** 2, atol=1e-4)
    z = np.linspace(-10, 10, 41)
    s, ds, dds = soft_positive(z, 2.0)
    assert np.all(s >= np.maximum(z, 0.0))
    assert np.allclose(ds, (soft_positive(z + h, 2.0)[0] - soft_positive(z - h, 2.0)[0]) / (2 * h))
    assert np.allclose(dds, (soft_positive(z + h, 2.0)[1] - soft_positive(z - h, 2.0)[1]) / (2 * h))


def test_target_shift_moves_the_target_round_the_obstacle_on_the_vehicles_side():
    """Catches a shift towards the obstacle or to the wrong side: a slot 3 m to the right of an
    obstacle's centre line, vehicle also right of it, must be moved right (to -y), out of the
    inflated radius, and back along the track by `stagger` times as much; far ahead of the
    obstacle nothing moves; the reported rate is the time derivative of the shift."""
    av = ObstacleAvoidance()
    obstacle = [(20.0, 3.0, 10.0)]  # centre 20 m ahead, 3 m to port of the vehicle
    w = _world(error=(-20.0, 0.0), slot_velocity=(1.2, 0.0), obstacles=obstacle)
    shift, rate, _ = av.target_shift(w)  # the slot sits abeam the obstacle centre
    slot_y = 0.0 + shift[0, 0, 1]
    assert slot_y < 3.0 - (10.0 + av.clearance) + 1e-9
    assert shift[0, 0, 0] == pytest.approx(-av.stagger * abs(shift[0, 0, 1]))  # falls back
    far = _world(error=(0.0, 0.0), slot_velocity=(1.2, 0.0), obstacles=[(200.0, 3.0, 10.0)])
    assert np.allclose(av.target_shift(far)[0], 0.0)
    # rate: the slot moves at 1.2 m/s towards the obstacle; compare with a finite difference
    dt = 1e-3
    w0 = _world(error=(-5.0, 0.0), slot_velocity=(1.2, 0.0), obstacles=obstacle)
    w1 = _world(error=(-5.0 - 1.2 * dt, 0.0), slot_velocity=(1.2, 0.0), obstacles=obstacle)
    s0, r0, _ = av.target_shift(w0)
    s1, _, _ = av.target_shift(w1)
    assert np.allclose((s1 - s0) / dt, r0, atol=1e-3)


def test_separation_field_pushes_close_vehicles_apart():
    """Catches a separation field that attracts, or acts beyond its range."""
    av = ObstacleAvoidance()
    near = _world((0, 0), (1.2, 0), neighbours=[(0.0, 2.0, 1.2, 0.0)])  # 2 m to port
    acc = av.acceleration(near)[0, 0]
    assert acc[1] < 0 and abs(acc[0]) < 1e-12
    far = _world((0, 0), (1.2, 0), neighbours=[(0.0, av.separation + 1.0, 1.2, 0.0)])
    assert np.allclose(av.acceleration(far), 0.0)
    assert np.linalg.norm(av.acceleration(_world((0, 0), (1.2, 0), neighbours=[(0.1, 0, 0, 0)]))) \
        <= 2 * av.max_accel + 1e-12


def _clearances(run) -> tuple[float, float]:
    """Smallest hull-obstacle surface gap and vehicle-vehicle distance over a run (m)."""
    ob = np.asarray(get_scenario("obstacle-v0").obstacles, float)
    pos = run.positions
    gap = np.hypot(pos[..., None, 0] - ob[:, 0], pos[..., None, 1] - ob[:, 1]) - ob[:, 2]
    return float(gap.min()), float(np.nanmin(run.min_separation))


def test_obstacle_v0_passes_the_gap_without_collision_and_reforms():
    """Catches an avoidance that lets a hull touch an obstacle or another vehicle, or leaves
    the formation broken: on obstacle-v0 (defaults) the scripted policy has no collision,
    keeps clear of the obstacles, and is formed at the end with a finite reform time."""
    cfg = make_config("obstacle-v0")
    run = run_batched(scripted_policy(cfg), cfg, [0, 1, 2], record_positions=True)
    s = run.summary
    assert np.all(s["collisions"] == 0)
    assert np.all(s["formed"]) and np.all(np.isfinite(s["reform_time"]))
    assert np.all(s["formation_error"] < cfg.formed_threshold)
    gap, sep = _clearances(run)
    assert gap > 0.5 * cfg.params.length + 1.0
    assert sep > cfg.collision_distance


def test_obstacle_v0_needs_avoidance():
    """Catches a vacuous scenario test: without the avoidance the same controller hits an
    obstacle (the formation is wider than the gap)."""
    cfg = make_config("obstacle-v0")
    run = run_batched(ConsensusPolicy.tuned(cfg), cfg, [0], max_steps=1150, record_positions=True)
    gap, _ = _clearances(run)
    assert gap < 0.5 * cfg.params.length
    assert run.summary["collisions"][0] > 0


@pytest.mark.slow
def test_obstacle_v0_many_seeds():
    """Catches avoidance that works only for lucky initial conditions: 24 more seeds, no hull
    may touch an obstacle, no vehicle contact at all (the starts are pushed apart, so every
    contact is the policy's), all must re-form."""
    cfg = make_config("obstacle-v0")
    run = run_batched(scripted_policy(cfg), cfg, list(range(10, 34)), record_positions=True)
    gap, sep = _clearances(run)
    assert gap > 0.5 * cfg.params.length
    assert np.all(run.summary["collisions"] == 0) and sep > cfg.collision_distance
    assert np.all(run.summary["formed"])
