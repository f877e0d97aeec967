"""The per-agent info contract (uuv_env/infos.py): flat, numeric, never NaN, the same keys at
reset and at every step, so that TorchRL / BenchMARL / RLlib can batch them."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_seed_test

from uuv_env import list_scenarios, make_env
from uuv_env.env import parallel_env
from uuv_env.infos import REASONS, REWARD_TERMS, UNSET, info_keys, reason_code

SCENARIOS = list_scenarios()


def _check_flat(info: dict) -> None:
    assert set(info) == info_keys(), sorted(set(info) ^ info_keys())
    for k, v in info.items():
        assert type(v) in (float, int, bool), (k, type(v))
        assert not (isinstance(v, float) and math.isnan(v)), k


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_same_flat_keys_at_reset_and_every_step(scenario):
    """Catches nested or string infos, NaN sentinels and keys that appear only at some steps
    (TorchRL builds its info spec from the reset infos and fills it at every step)."""
    e = make_env(scenario, max_cycles=30)
    _, infos = e.reset(seed=2)
    assert set(infos) == set(e.possible_agents)
    for info in infos.values():
        _check_flat(info)
        assert info["formation_error_free"] == UNSET and info["episode_end"] is False
        assert info["TimeLimit.truncated"] is False and info["reason"] == 0
        assert all(info[f"reward_{k}"] == 0.0 for k in REWARD_TERMS)
    rng = np.random.default_rng(0)
    steps = 0
    while e.agents:
        _, rew, _, trunc, infos = e.step({a: rng.uniform(-1, 1, 2) for a in e.agents})
        steps += 1
        for a, info in infos.items():
            _check_flat(info)
            assert rew[a] == pytest.approx(sum(info[f"reward_{k}"] for k in REWARD_TERMS), abs=1e-12)
            assert e.last_reward_terms["slot"][e.possible_agents.index(a)] == info["reward_slot"]
            assert info["episode_end"] is (steps == 30) and info["TimeLimit.truncated"] is trunc[a]
            assert (info["formation_error_free"] >= 0.0) is (steps == 30)
            if not info["formed"]:
                assert info["reform_time"] == info["reform_path_length"] == UNSET
            else:
                assert info["reform_time"] >= 0.0 and info["reform_path_length"] >= 0.0


def test_reform_figures_valid_once_formed():
    """Catches the reform sentinel leaking into a formed episode (keep-v0 forms from reset)."""
    e = make_env("keep-v0")
    e.reset(seed=0)
    formed = None
    for _ in range(e.config.max_cycles):
        _, _, _, _, infos = e.step({a: np.zeros(2) for a in e.agents})
        if infos["uuv_0"]["formed"]:
            formed = infos["uuv_0"]
            break
    if formed is None:
        pytest.skip("keep-v0 did not form under zero actions; nothing to check")
    assert formed["reform_time"] > 0.0 and formed["reform_time"] <= formed["time"]
    assert formed["reform_path_length"] >= 0.0


def test_termination_reason_code():
    """Catches a string or missing reason on a physics blow-up, and unknown reasons mapping to 0."""
    e = make_env("keep-v0")
    e.reset(seed=0)
    e.core.state.phys[3, 0, 3] = 1e308
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, _, term, _, infos = e.step({a: np.zeros(2) for a in e.agents})
    assert all(term.values())
    info = infos["uuv_0"]
    _check_flat(info)
    assert REASONS[info["reason"]] in ("non_finite_state", "state_out_of_bounds")
    assert info["TimeLimit.truncated"] is False and info["episode_end"] is True
    assert reason_code("") == 0
    with pytest.raises(ValueError, match="'exploded' is unknown"):
        reason_code("exploded")


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_pettingzoo_parallel_seed_test(scenario):
    """Catches non-determinism under a seed, and info values that differ from themselves (NaN)."""
    parallel_seed_test(lambda: parallel_env(scenario=scenario, max_cycles=40), num_cycles=50)


def test_vector_env_final_infos_match_the_pettingzoo_env():
    """Catches the SB3 VecEnv reporting other episode-end keys or values than the PettingZoo env."""
    pytest.importorskip("stable_baselines3", reason="the SB3 VecEnv needs the rl extra")
    from uuv_env import make_vec_env

    venv = make_vec_env("keep-v0", num_envs=1, seed=5, max_cycles=6)
    ref = make_env("keep-v0", max_cycles=6)
    venv.reset()
    _, ref_reset = ref.reset(seed=5)
    assert venv.reset_infos == [ref_reset[a] for a in ref.possible_agents]
    n = len(ref.possible_agents)
    for _ in range(6):
        _, _, done, infos = venv.step(np.zeros((n, 2), np.float32))
        _, _, _, _, ref_infos = ref.step({a: np.zeros(2) for a in ref.agents})
    assert done.all()
    for i, a in enumerate(ref.possible_agents):
        got = dict(infos[i])
        assert got.pop("terminal_observation").shape == ref.observation_space(a).shape
        assert got == ref_infos[a]


def test_demo_prints_no_sentinel_as_a_reform_time(tmp_path, capsys):
    """Catches the demo printing the -1.0 sentinel as if it were a time to re-form."""
    from baselines.cli import main as cli_main

    assert cli_main(["demo", "--scenario", "reform-v0", "--policy", "random", "--max-cycles", "5",
                     "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("reform_time"))
    assert "not formed" in line and "-1.000" not in out


def _reference_rows(core, b, final, terms, truncated, reason):
    """The per-vehicle info dicts written out plainly from their definition (the contract
    ``Core.episode_info`` must keep value for value and key for key)."""
    from uuv_env.planning import formation_error_free

    st = core.state
    team = st.metrics.summary(b, missing=UNSET)
    team["time"] = float(core.time()[b])
    names = core.reward_term_names()
    per_term = ({f"reward_{k}": [0.0] * core.n for k in names} if terms is None
                else {f"reward_{k}": terms[k][b].tolist() for k in names})
    team["TimeLimit.truncated"] = bool(truncated)
    team["reason"] = reason_code(reason)
    team["episode_end"] = bool(final)
    pos = st.phys[:2, b].T
    team["formation_error_free"] = float(formation_error_free(pos, core.task)) if final else UNSET
    err = pos - core.slots_world()[b]
    slot_error = np.hypot(err[:, 0], err[:, 1]).tolist()
    path, group = st.metrics.path[b].tolist(), st.group[b].tolist()
    return [{**team, "slot_error": slot_error[i], "path_length": path[i], "group": int(group[i]),
             **{k: float(v[i]) for k, v in per_term.items()}} for i in range(core.n)]


@pytest.mark.parametrize("scenario", ["keep-v2", "obstacle-v1", "reform-v0"])
def test_episode_info_rows_are_their_definition_bit_for_bit(scenario):
    """Catches a faster ``Core.episode_info`` that changes a value, a type or the key order
    (its slot errors come from environment b's slots alone, the reference from slots_world())."""
    from uuv_env.core import Core
    from uuv_env.env import make_config

    core = Core(make_config(scenario), 3)
    core.reset([5, 6, 7])
    rng = np.random.default_rng(0)
    for k in range(40):
        res = core.step(rng.uniform(-1, 1, (3, core.n, 2)))
        for b in range(3):
            args = (b, k % 7 == 0, res.terms if k % 2 else None, k % 5 == 0, "")
            got, want = core.episode_info(*args), _reference_rows(core, *args)
            assert [list(r) for r in got] == [list(r) for r in want]
            assert [[(type(v), v) for v in r.values()] for r in got] == \
                [[(type(v), v) for v in r.values()] for r in want]
