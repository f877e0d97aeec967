"""The predictor's yaw damping (``baselines/scripted/predictor.py``, "Yaw damping")."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import make_policy
from baselines.scripted.base import decode_world
from uuv_env.core import Core
from uuv_env.env import make_config


def _observations(scenario: str, steps: int = 30, seeds=(5, 6)):
    """Observations of a core after ``steps`` steps of the predictor (turning vehicles)."""
    cfg = make_config(scenario)
    core = Core(cfg, len(seeds))
    obs = core.reset(list(seeds))
    law = make_policy("predictor", cfg)
    law.reset(list(seeds))
    for _ in range(steps):
        obs = core.step(law.act_batch(obs)).obs
    return cfg, obs


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), "0.5"])
def test_bad_yaw_damping_is_refused_by_name(bad):
    """Catches a damping gain that is silently accepted (a negative one destabilises the yaw)."""
    with pytest.raises(ValueError, match="yaw_damping"):
        make_policy("predictor", make_config("keep-v2"), yaw_damping=bad)


def test_damping_term_is_minus_k_times_the_yaw_rate_off_the_course_rate():
    """Catches a sign or frame error in the damping term: it lies along the body y axis, it is
    zero where the yaw rate equals the course rate, and it is linear in the gain."""
    cfg, obs = _observations("keep-v2")
    law = make_policy("predictor", cfg, yaw_damping=0.5)
    w = decode_world(obs, law.layout, cfg.obs_frame, ground=cfg.current_model == "relative")
    acc = np.random.default_rng(0).normal(0.0, 0.2, w.velocity.shape)
    d = law.damp_yaw(w, acc)
    assert np.allclose(np.sum(d * w.heading, axis=-1), 0.0, atol=1e-12)  # lateral only
    hand_v = w.velocity + (law.hand_length * w.r)[..., None] * np.stack(
        [-w.heading[..., 1], w.heading[..., 0]], -1)
    speed2 = np.maximum(np.sum(hand_v ** 2, axis=-1), 0.25)
    course = (hand_v[..., 0] * acc[..., 1] - hand_v[..., 1] * acc[..., 0]) / speed2
    side = np.sum(d * np.stack([-w.heading[..., 1], w.heading[..., 0]], -1), axis=-1)
    assert np.allclose(side, -0.5 * (w.r - course), atol=1e-12)
    law.yaw_damping = 1.0
    assert np.allclose(law.damp_yaw(w, acc), 2.0 * d, atol=1e-12)


def test_zero_damping_gives_the_undamped_law():
    """Catches a damping that leaks into the law when it is switched off."""
    cfg, obs = _observations("keep-v2")
    off = make_policy("predictor", cfg, yaw_damping=0.0)
    on = make_policy("predictor", cfg)
    a_off, a_on = off.act_batch(obs), on.act_batch(obs)
    w = decode_world(obs, on.layout, cfg.obs_frame, ground=cfg.current_model == "relative")
    assert np.abs(w.r).max() > 1e-3  # the vehicles are turning: the damping has something to do
    assert not np.array_equal(a_off, a_on)


def test_finned_hull_is_left_to_its_autopilot():
    """Catches the damping acting on the finned hull, whose autopilot closes its own heading
    loop (the hand-point linearisation does not apply to it)."""
    cfg, obs = _observations("obstacle-real-v2", steps=5)
    a0 = make_policy("predictor", cfg, yaw_damping=0.0).act_batch(obs)
    a1 = make_policy("predictor", cfg).act_batch(obs)
    np.testing.assert_array_equal(a0, a1)


def test_sweep_writes_one_row_per_cell(tmp_path, capsys):
    """Catches the sweep dropping or mislabelling cells (its table backs the documented choice),
    and the limit cycle coming back: at zero delay on keep-v2, seed 1004's outer vehicles fall
    into a saturated yaw oscillation in the turn reversals without the damping and end formed
    with it."""
    import json

    from baselines.experiments import yaw_damping

    yaw_damping.main(["--seeds", "1", "--first-seed", "1004", "--scenarios", "keep-v2",
                      "--gains", "0", "0.5", "--delays", "0", "--out", str(tmp_path)])
    rows = json.loads((tmp_path / "yaw_damping.json").read_text())["rows"]
    assert [(r["yaw_damping"], r["delay_s"]) for r in rows] == [(0.0, 0.0), (0.5, 0.0)]
    assert rows[0]["formed"] == 0.0 and rows[1]["formed"] == 1.0
    assert rows[0]["error_mean"] > 1.5 * rows[1]["error_mean"]
    assert "| 0.5 |" in (tmp_path / "yaw_damping.md").read_text()


@pytest.mark.parametrize("argv", [["--gains", "-1"], ["--seeds", "0"]])
def test_sweep_refuses_bad_arguments_by_name(argv, capsys):
    """Catches a sweep that runs on a negative gain or no seeds."""
    from baselines.experiments import yaw_damping

    with pytest.raises(SystemExit):
        yaw_damping.main(argv)
    assert argv[0] in capsys.readouterr().err
