"""Every scenario pickles on both backends: the PettingZoo env, the SB3 vector env and the config
survive ``pickle.dumps`` / ``pickle.loads`` mid-episode and then step exactly like the original
(SubprocVecEnv, multiprocessing and Ray workers pickle their environments)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from uuv_env import kernels, list_scenarios, make_env
from uuv_env.env import make_config

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not kernels.available(), reason="numba is not installed (pip install 'uuv-env[fast]')"))]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", list_scenarios())
def test_env_and_config_pickle_and_step_identically(name, backend):
    """Catches an environment that cannot be pickled (a lambda or a local function in its
    state, as the loss curve of obstacle-real-v1 was) or whose copy steps differently."""
    config = make_config(name, backend=backend, max_cycles=12)
    assert pickle.loads(pickle.dumps(config)) == config
    env = make_env(config=config)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    copy = pickle.loads(pickle.dumps(env))
    for _ in range(4):
        actions = {a: rng.uniform(-1, 1, 2) for a in env.agents}
        got, want = copy.step(actions), env.step(actions)
        for part_got, part_want in zip(got, want):
            for agent in part_want:
                np.testing.assert_array_equal(np.asarray(part_got[agent], dtype=object),
                                              np.asarray(part_want[agent], dtype=object))


@pytest.mark.parametrize("name", ["keep-v1", "obstacle-real-v1"])
def test_vector_env_pickles_and_steps_identically(name):
    """Catches the SB3 vector env (what SubprocVecEnv and Ray ship to a worker) failing to
    pickle, or its copy diverging."""
    pytest.importorskip("stable_baselines3")
    from uuv_env.vector import UUVVecEnv

    venv = UUVVecEnv(name, num_envs=2, max_cycles=12)
    venv.seed(5)
    venv.reset()
    copy = pickle.loads(pickle.dumps(venv))
    rng = np.random.default_rng(1)
    for _ in range(3):
        actions = rng.uniform(-1, 1, (venv.num_envs, 2)).astype(np.float32)
        got, want = copy.step(actions), venv.step(actions)
        for part_got, part_want in zip(got[:3], want[:3]):
            np.testing.assert_array_equal(part_got, part_want)
