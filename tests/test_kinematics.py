"""The kinematics record (uuv_env/kinematics.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uuv_env.kinematics import Kinematics
from uuv_env.reference import Reference


def _phys(rng, b: int = 2, n: int = 3) -> np.ndarray:
    return np.stack([rng.normal(0, 10, (b, n)), rng.normal(0, 10, (b, n)), rng.uniform(-3, 3, (b, n)),
                     rng.uniform(0, 2, (b, n)), rng.normal(0, 0.2, (b, n)), rng.normal(0, 0.1, (b, n))])


def test_world_velocity_and_slot_errors(rng):
    """Catches a body-to-world rotation with the wrong sign, or slot errors against the wrong
    slots."""
    phys = _phys(rng)
    ref = Reference()(np.array([3.0, 7.0]))
    delta = rng.normal(size=(2, 3, 2))
    k = Kinematics.from_state(phys, ref, delta)
    x, y, psi, u, v, _ = phys
    np.testing.assert_allclose(k.vx + 1j * k.vy, (u + 1j * v) * np.exp(1j * psi))
    spos, svel, _ = ref.slots(delta)
    np.testing.assert_allclose(k.slots(), spos)
    np.testing.assert_allclose(np.stack([k.ex, k.ey], -1), phys[:2].transpose(1, 2, 0) - spos)
    np.testing.assert_allclose(k.evx, k.vx - svel[..., 0])
    assert k.reference is ref and k.num_envs == 2


def test_current_adds_to_the_world_velocity(rng):
    """Catches a relative-velocity current that is not added to the velocity over ground."""
    phys = _phys(rng)
    ref = Reference()(np.zeros(2))
    delta = np.zeros((2, 3, 2))
    cur = rng.normal(size=(2, 2, 3))
    still, moving = Kinematics.from_state(phys, ref, delta), Kinematics.from_state(phys, ref, delta, cur)
    np.testing.assert_allclose(moving.vx - still.vx, cur[0])
    np.testing.assert_allclose(moving.evy - still.evy, cur[1])


def test_distances_and_immutability(rng):
    """Catches an asymmetric distance matrix, and a record that a stage could overwrite."""
    k = Kinematics.from_state(_phys(rng), Reference()(np.zeros(2)), np.zeros((2, 3, 2)))
    d = k.distances()
    np.testing.assert_allclose(d, d.transpose(0, 2, 1))
    assert np.all(np.diagonal(d, axis1=1, axis2=2) == 0.0)
    np.testing.assert_allclose(d[1, 0, 2], np.hypot(k.x[1, 0] - k.x[1, 2], k.y[1, 0] - k.y[1, 2]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        k.x = k.y


def test_slots_of_one_environment_are_that_row_of_all_slots():
    """Catches ``Kinematics.slots(b)`` / ``Core.slots_world(b)`` (the info dicts' slot errors)
    drifting from the batch form, bit for bit, before and after the first step."""
    from uuv_env.core import Core
    from uuv_env.env import make_config

    core = Core(make_config("keep-v2"), 3)
    core.reset([1, 2, 3])
    for _ in range(2):
        for b in range(3):
            np.testing.assert_array_equal(core.slots_world(b), core.slots_world()[b])
        core.step(np.zeros((3, core.n, 2)))
    kin = core.last_kinematics
    for b in range(3):
        np.testing.assert_array_equal(kin.slots(b), kin.slots()[b])
