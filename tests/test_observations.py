"""Observation layout (uuv_env/observations.py): sizes, named slices, bounds."""

from __future__ import annotations

import numpy as np
import pytest

from uuv_env.observations import NEIGHBOUR_FIELDS, OBSTACLE_FIELDS, OWN_FIELDS, ObservationLayout


def _width(fields) -> int:
    return sum(w for _, w in fields)


@pytest.mark.parametrize("n,k", [(2, 0), (9, 3), (12, 5)])
def test_size_grows_with_team_and_obstacles(n, k):
    """Catches a size formula that drifts from the blocks: own + (N - 1) neighbours + K obstacles."""
    lay = ObservationLayout(n, k)
    assert lay.size == _width(OWN_FIELDS) + (n - 1) * _width(NEIGHBOUR_FIELDS) + k * _width(OBSTACLE_FIELDS)


def test_named_slices_tile_the_vector_exactly_once():
    """Catches overlapping or missing indices between the own, neighbour and obstacle blocks."""
    lay = ObservationLayout(5, 2)
    hits = np.zeros(lay.size, int)
    for sl in lay.own.values():
        hits[sl] += 1
    for k in range(lay.num_vehicles - 1):
        base = lay.neighbour_start + k * lay.neighbour_size
        for sl in lay.neighbour.values():
            hits[base + sl.start:base + sl.stop] += 1
    for k in range(lay.num_obstacles):
        base = lay.obstacle_start + k * lay.obstacle_size
        for sl in lay.obstacle.values():
            hits[base + sl.start:base + sl.stop] += 1
    assert np.all(hits == 1)


def test_field_readers_return_the_written_values(rng):
    """Catches readers (neighbours / obstacles / own_field) that decode the wrong indices."""
    lay = ObservationLayout(4, 2)
    obs = np.zeros((3, lay.size))
    want_age = rng.uniform(size=(3, 3, 1))
    for k in range(3):
        obs[:, lay.neighbour_start + k * lay.neighbour_size + lay.neighbour["age"].start] = want_age[:, k, 0]
    want_r = rng.uniform(size=(3, 2, 1))
    for k in range(2):
        obs[:, lay.obstacle_start + k * lay.obstacle_size + lay.obstacle["radius"].start] = want_r[:, k, 0]
    obs[:, lay.own["pinned"]] = 1.0
    np.testing.assert_array_equal(lay.neighbours(obs, "age"), want_age)
    np.testing.assert_array_equal(lay.obstacles(obs, "radius"), want_r)
    assert np.all(lay.own_field(obs, "pinned") == 1.0)


def test_neighbour_index_skips_self_in_order():
    """Catches neighbour blocks that include the vehicle itself or lose the index order."""
    idx = ObservationLayout.neighbour_index(4)
    assert idx.tolist() == [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]


def test_bounds_are_finite_and_ordered_and_nonnegative_where_they_must_be():
    """Catches infinite or inverted bounds, and negative lows for ages, links and flags."""
    lay = ObservationLayout(3, 1)
    lo, hi = lay.bounds(pos=50.0, vel=3.0, age=2.0)
    assert lo.dtype == hi.dtype == np.float32 and np.all(np.isfinite(lo)) and np.all(lo < hi)
    assert np.all(lay.neighbours(lo, "age") == 0.0) and np.all(lay.neighbours(hi, "age") == 2.0)
    assert np.all(lay.obstacles(lo, "present") == 0.0)


def test_env_space_matches_layout(scenario, short_env):
    """Catches an env observation space whose size disagrees with its published layout."""
    env = short_env(scenario, num_vehicles=5)
    obs, _ = env.reset(seed=0)
    assert env.observation_space("uuv_0").shape == (env.layout.size,)
    assert obs["uuv_0"].shape == (ObservationLayout.for_config(env.config).size,)
    k = env.config.max_neighbours  # None: every other vehicle; k: the k nearest, with ids
    blocks = 4 if k is None else min(k, 4)
    width = 14 + 2 * env.config.obs_slot_offset + (0 if k is None else 2) \
        + 6 * (env.config.plan_source == "messages")  # the broadcast plan (v2)
    want = 14 + width * blocks + 4 * env.config.num_obstacles_obs
    assert env.layout.size == want


def test_the_observation_table_names_every_field():
    """Catches a field added to the layout but missing from the one published table."""
    import uuv_env.observations as O
    from uuv_env.observations import NEIGHBOUR_FIELDS_WITH_OFFSET

    table = O.__doc__
    for block, fields in (("own", OWN_FIELDS), ("neighbour k", NEIGHBOUR_FIELDS_WITH_OFFSET),
                          ("obstacle k", OBSTACLE_FIELDS)):
        for name, _ in fields:
            assert any(line.split()[:len(block.split()) + 1] == block.split() + [name]
                       for line in table.splitlines()), (block, name)


def test_builder_writes_each_named_field_world_frame():
    """Catches the observation builder writing a quantity under the wrong name (decoded
    through the layout, every field must be the quantity the table says)."""
    from uuv_env.core import Core
    from uuv_env.env import make_config

    core = Core(make_config("obstacle-v1", obs_frame="world", delay="none", ranging_noise=0.0,
                            nav_drift=0.0), num_envs=2)
    core.reset(seeds=1)
    for _ in range(3):
        res = core.step(np.full((2, core.n, 2), 0.3))
    lay, kin, obs = core.layout, core.kinematics(), res.obs
    own = lambda name: lay.own_field(obs, name)  # noqa: E731
    np.testing.assert_allclose(own("heading"), np.stack([kin.c, kin.s], -1), atol=1e-6)
    access = core.access[None, :, None]
    np.testing.assert_allclose(own("slot_error"), np.stack([kin.ex, kin.ey], -1) * access, atol=1e-4)
    np.testing.assert_allclose(own("slot_velocity"), kin.svel, atol=1e-6)
    np.testing.assert_allclose(own("body_velocity"), np.stack([kin.u, kin.v, kin.r], -1), atol=1e-6)
    np.testing.assert_array_equal(own("pinned")[..., 0], np.broadcast_to(core.pinning, (2, core.n)))
    others = lay.neighbour_index(core.n)
    pos = core.positions()
    rel = pos[:, others] - pos[:, :, None]  # no delay: the neighbours' positions now
    np.testing.assert_allclose(lay.neighbours(obs, "rel_position"), rel, atol=1e-3)
    np.testing.assert_array_equal(lay.neighbours(obs, "age"), 0.0)
    slots = core.slots_world()
    np.testing.assert_allclose(lay.neighbours(obs, "slot_offset"), slots[:, others] - slots[:, :, None],
                               atol=1e-3)
    assert np.all(lay.obstacles(obs, "present")[..., 0] == 1.0)


def test_the_field_table_says_which_fields_the_body_frame_rotates():
    """Catches the table of uuv_env/observation_fields.py and the builder disagreeing on which
    fields are body-frame vectors: from the same state, exactly the rows marked ``rotated``
    differ between obs_frame="world" and "body"."""
    from uuv_env.core import Core
    from uuv_env.env import make_config

    out = {}
    for frame in ("world", "body"):
        core = Core(make_config("obstacle-v2", obs_frame=frame, max_neighbours=4), num_envs=2)
        core.reset(seeds=3)
        for _ in range(5):
            obs = core.step(np.full((2, core.n, 2), 0.4)).obs
        out[frame] = obs
    lay = core.layout
    for start, rows in lay.blocks():
        at = start
        for row in rows:
            w, b = out["world"][..., at:at + row.width], out["body"][..., at:at + row.width]
            if np.any(w):  # an all-zero field (say, no obstacle in view) tells nothing
                assert np.array_equal(w, b) != row.rotated, (start, row.name)
            at += row.width


def test_bounds_follow_the_field_table():
    """Catches a bound written by hand that the field table does not say."""
    from uuv_env.observation_fields import ALL

    lay = ObservationLayout(5, 2, slot_offset=True, max_neighbours=3, plan=True)
    per = dict(one=1.0, position=500.0, velocity=10.0, relative_velocity=20.0, rate=5.0,
               acceleration=10.0, age=60.0, link=2.0)
    lo, hi = lay.bounds(500.0, 10.0, 60.0, link=2.0)
    facts = {f.name: f for f in ALL}
    for start, rows in lay.blocks():
        at = start
        for row in rows:
            kinds = [row.bound] * row.width
            if row.last:
                kinds[-1] = facts[row.last].bound
            for q, kind in enumerate(kinds):
                assert hi[at + q] == np.float32(per[kind]), (row.name, q)
                assert lo[at + q] == (-hi[at + q] if row.signed else 0.0), (row.name, q)
            at += row.width
