"""observation_scales (uuv_env/observations.py): per-entry divisors that bring observations to O(1)."""

from __future__ import annotations

import numpy as np
import pytest

from uuv_env import make_config
from uuv_env.core import Core
from uuv_env.observations import TYPICAL_SCALES, ObservationLayout, observation_scales


@pytest.mark.parametrize("offset", [False, True])
def test_scales_follow_the_named_fields(offset):
    """Catches a scale vector misaligned with the layout: every named field of every block
    must carry its typical magnitude (the yaw rate its own)."""
    lay = ObservationLayout(4, 2, slot_offset=offset)
    s = observation_scales(lay, slot_error=3.0)
    assert s.shape == (lay.size,) and s.dtype == np.float32 and np.all(s > 0)
    assert np.all(lay.own_field(s, "slot_error") == 3.0)
    np.testing.assert_allclose(lay.own_field(s, "body_velocity"),
                               [1.0, 1.0, TYPICAL_SCALES["yaw_rate"]], rtol=1e-6)
    for name in lay.neighbour_fields:
        np.testing.assert_allclose(lay.neighbours(s, name[0]), TYPICAL_SCALES[name[0]], rtol=1e-6)
    assert np.all(lay.obstacles(s, "rel_position") == TYPICAL_SCALES["rel_position"])
    assert np.all(lay.obstacles(s, "radius") == TYPICAL_SCALES["radius"])


def test_scaled_observations_of_a_held_formation_are_order_one():
    """Catches scales far from the values a vehicle sees: while the consensus baseline holds
    keep-v1, the scaled observations stay within +-10 (the clip) and most entries of order 1."""
    from baselines.scripted.registry import make_policy

    cfg = make_config("keep-v1", max_cycles=200)
    core = Core(cfg, num_envs=2)
    obs = core.reset(seeds=[0, 1])
    pol = make_policy("consensus", cfg)
    pol.reset([0, 1])
    s = observation_scales(core.layout)
    seen = []
    for _ in range(200):
        obs = core.step(pol.act_batch(obs)).obs
        seen.append(np.abs(obs / s))
    seen = np.array(seen)
    assert seen.max() < 10.0
    assert np.percentile(seen, 99) < 5.0
    # the raw bounds (500 m for positions) would leave the positions at ~1e-2: not O(1)
    assert np.percentile(np.abs(core.layout.neighbours(seen, "rel_position")), 90) > 0.1


@pytest.mark.parametrize("kw", [dict(no_such=1.0), dict(slot_error=0.0), dict(slot_error=np.nan),
                                dict(slot_error=True)])
def test_bad_scale_overrides_raise(kw):
    """Catches silently accepted unknown or non-positive scales."""
    with pytest.raises(ValueError, match="observation_scales"):
        observation_scales(ObservationLayout(3, 0), **kw)
