"""EnvConfig.delay_range: a constant delay drawn per episode and per environment."""

from __future__ import annotations

import numpy as np
import pytest

from uuv_env.core import Core
from uuv_env.env import make_config


def _cfg(**over):
    return make_config("keep-v2", delay="constant", delay_range=(0.0, 4.0), **over)


def test_each_environment_draws_its_own_delay_independently_of_the_batch():
    """Catches a delay drawn from a shared stream (env b of a batch must equal its seed alone)."""
    batch = Core(_cfg(), 3)
    batch.reset([7, 8, 9])
    alone = Core(_cfg(), 1)
    alone.reset([8])
    assert batch.episode_delay[1] == alone.episode_delay[0]
    assert len(set(batch.episode_delay.tolist())) == 3
    assert np.all((batch.episode_delay >= 0.0) & (batch.episode_delay <= 4.0))


def test_the_drawn_delay_is_the_message_age():
    """Catches a drawn delay that does not reach the channel: ages = ceil(tau / T) T."""
    core = Core(_cfg(ranging_noise=0.0), 2)
    core.reset([1, 2])
    res = None
    for _ in range(80):
        res = core.step(np.zeros((2, 9, 2)))
    age = core.layout.neighbours(res.obs, "age")[..., 0]
    want = np.ceil(core.episode_delay / 0.1 - 1e-9) * 0.1
    np.testing.assert_allclose(age, np.broadcast_to(want[:, None, None], age.shape), atol=1e-5)


def test_a_new_episode_draws_a_new_delay_and_a_seed_repeats_it():
    """Catches one delay for every episode, or a draw that is not reproducible."""
    core = Core(_cfg(), 1)
    core.reset([5])
    first = core.episode_delay[0]
    core.reset(None)
    assert core.episode_delay[0] != first
    core.reset([5])
    assert core.episode_delay[0] == first


def test_the_ring_covers_the_top_of_the_range():
    """Catches a ring sized from delay_time while delays reach the range's high end."""
    assert _cfg(delay_time=0.1).delay_steps_max == 40


@pytest.mark.parametrize("bad", [(1.0,), (3.0, 1.0), (-1.0, 2.0), "0-4"])
def test_bad_ranges_name_the_field(bad):
    """Catches a malformed range accepted or reported without its field name."""
    with pytest.raises(ValueError, match="delay_range"):
        make_config("keep-v2", delay="constant", delay_range=bad)


def test_range_needs_the_constant_model():
    """Catches a range silently ignored under another delay model."""
    with pytest.raises(ValueError, match="delay_range.*constant"):
        make_config("keep-v2", delay="uniform", delay_range=(0.0, 1.0))
