"""The v0 scenarios are frozen: 200-step trajectories must equal the pinned ones.

The pinned digests in ``tests/data/v0_digests.json`` were computed before the v1 scenarios
and the core restructuring; any change to physics, comms, observations, rewards or the v0
info keys shows up here. The obstacle-v0 "late" case covers the reform event at t = 115 s.

Each case is checked two ways (``tests/digests.py``). Its reference values (per-step rewards,
errors, separations, observation summaries and event counts, and the final state) are always
compared within ``TOLERANCES``, which cover the measured differences between CPU code paths.
Its digest is compared exactly when this machine computes every operation the case uses like
the machine that recorded it (``tests/numerics.py``); where it does not, for example SVML's
``exp`` on an AVX-512 CPU against glibc's elsewhere, a bit-for-bit comparison says nothing
about the code, and the test says so in a warning instead.
"""

import json
import warnings

import numpy as np
import pytest

from tests import numerics
from tests.digests import (DIGEST_FILE, TOLERANCES, V0_CASES, V1_CASES, V1_DIGEST_FILE,
                           case_rollout, compare, load_references)

PINNED = json.loads(DIGEST_FILE.read_text())
V1_PINNED = json.loads(V1_DIGEST_FILE.read_text())
REFERENCES = load_references()


def check_case(name: str, pinned: str) -> None:
    ref = REFERENCES[name]
    run = case_rollout(name)
    unrecorded = sorted(run.called - set(ref["numerics"]))
    assert not unrecorded, (f"{name} now calls {unrecorded}, which its recorded fingerprint does not "
                            "cover: record the references again (python -m tests.digests --references)")
    problems = compare(run.values, ref["values"])
    assert not problems, f"{name} left its reference values:\n" + "\n".join(problems)
    differ = numerics.differing(ref["numerics"])
    if differ:
        warnings.warn(numerics.DigestNotComparable(
            f"{name}: {', '.join(differ)} give other bits here than on the machine that recorded "
            "the digest; compared within tolerances only"), stacklevel=2)
    else:
        assert run.digest == pinned


def test_every_case_is_pinned():
    assert sorted(PINNED) == sorted(V0_CASES)
    assert sorted(V1_PINNED) == sorted(V1_CASES)
    assert sorted(REFERENCES) == sorted([*V0_CASES, *V1_CASES])


@pytest.mark.parametrize("name", sorted(V0_CASES))
def test_v0_trajectory_unchanged(name):
    check_case(name, PINNED[name])


@pytest.mark.parametrize("name", sorted(V1_CASES))
def test_v1_trajectory_unchanged(name):
    """Pins the v1 scenarios against accidental change (a deliberate change regenerates
    ``tests/data/v1_digests.json`` with ``python -m tests.digests --v1`` and says so)."""
    check_case(name, V1_PINNED[name])


def test_tolerances_still_catch_a_small_change():
    """Catches reference checks too loose to fail: the keep-v0 values with one reward moved by
    1e-8 (or one count by one) leave the reference, and the values themselves do not."""
    ref = REFERENCES["keep-v0/default"]["values"]
    assert not compare(ref, ref)
    moved = {**ref, "reward": [ref["reward"][0] + 1e-8, *ref["reward"][1:]]}
    assert compare(moved, ref) and "reward" in compare(moved, ref)[0]
    counts = [list(c) for c in ref["counts"]]
    counts[-1][4] += 1
    assert compare({**ref, "counts": counts}, ref)
    assert set(TOLERANCES) == set(ref)


def test_fingerprint_sees_a_different_implementation(monkeypatch):
    """Catches a fingerprint blind to the code path: np.exp moved by one ulp on one input in a
    thousand gives another probe hash, so the exact digest check would not be applied."""
    exp = np.exp

    def other_exp(x, *args, **kwargs):
        y = exp(x, *args, **kwargs)
        if isinstance(y, np.ndarray) and y.size >= 1000:
            y = y.copy()
            y[::1000] = np.nextafter(y[::1000], np.inf)
        return y

    here = numerics.probe_hash.__wrapped__("exp")
    monkeypatch.setattr(np, "exp", other_exp)
    assert numerics.probe_hash.__wrapped__("exp") != here
