"""Trajectory digests: a SHA-256 over everything a rollout exposes, and reference values.

``rollout`` runs one seeded episode prefix through the PettingZoo adapter with a scripted
action sequence drawn from its own generator (so the actions do not depend on the
environment) and hashes the observations, rewards, terminations, truncations, the numeric
infos and the physical state at every step. ``tests/data/v0_digests.json`` pins the v0
scenarios, which must never change; ``tests/data/v1_digests.json`` the v1 scenarios.

A digest is only comparable between machines that compute the rollout bit for bit alike, and
some of its operations depend on the CPU's vector unit (``tests/numerics.py``). So each case
also keeps, in ``tests/data/trajectory_references.json``, the fingerprint of those operations
on the machine that recorded the digest and a compact set of reference values (per-step
reward, formation error, minimum separation and observation summaries, event counts, and the
final physical state). ``tests/test_v0_digests.py`` always compares the values within
:data:`TOLERANCES`, and compares the digest exactly where the fingerprint matches.

Recording (review the diff before committing it):

- ``python -m tests.digests`` rewrites the v0 digests and their references (never, in
  practice: v0 is frozen);
- ``python -m tests.digests --v1`` the same for v1 (only when the v1 scenarios change on
  purpose);
- ``python -m tests.digests --references`` only the references and fingerprints, on a machine
  that reproduces every pinned digest (it refuses otherwise).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tests.numerics import Trace, fingerprint

DIGEST_FILE = Path(__file__).parent / "data" / "v0_digests.json"
V1_DIGEST_FILE = Path(__file__).parent / "data" / "v1_digests.json"
REFERENCE_FILE = Path(__file__).parent / "data" / "trajectory_references.json"

#: (scenario, overrides) pairs pinned by the digest file.
V0_CASES: dict[str, tuple[str, dict]] = {
    "keep-v0/default": ("keep-v0", {}),
    "keep-v0/acoustic-loss": ("keep-v0", dict(delay="acoustic", delay_time=0.2, delay_jitter=0.1,
                                              packet_loss=0.2, topology="ring")),
    "keep-v0/current-accel": ("keep-v0", dict(current=(0.1, 0.2), current_amplitude=0.05,
                                              action_mode="accel", accel_max=0.1, obs_frame="world")),
    "reform-v0/default": ("reform-v0", {}),
    "reform-v0/range-pinned": ("reform-v0", dict(topology="range", comm_range=40.0, pinned=(0, 3, 8),
                                                 delay="constant", delay_time=0.5)),
    "obstacle-v0/default": ("obstacle-v0", {}),
    "obstacle-v0/late": ("obstacle-v0", dict(packet_loss=0.1)),
}


#: The v1 scenarios as released, with their info keys (pins refactorings of the core).
V1_CASES: dict[str, tuple[str, dict]] = {
    "keep-v1/default": ("keep-v1", {}),
    "keep-v1/current-loss": ("keep-v1", dict(current=(0.1, 0.3), current_amplitude=0.1,
                                             packet_loss=0.3, obs_frame="world")),
    "reform-v1/default": ("reform-v1", {}),
    "obstacle-v1/default": ("obstacle-v1", {}),
    "obstacle-v1/accel": ("obstacle-v1", dict(action_mode="accel", accel_max=0.1, topology="range",
                                              comm_range=60.0, delay="acoustic")),
    "obstacle-real-v1/default": ("obstacle-real-v1", {}),
}


def _feed(h, value) -> None:
    if isinstance(value, dict):
        for k in sorted(value):
            h.update(str(k).encode())
            _feed(h, value[k])
    elif isinstance(value, (list, tuple)):
        for v in value:
            _feed(h, v)
    elif isinstance(value, np.ndarray):
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, bool):
        h.update(b"T" if value else b"F")
    elif isinstance(value, (int, float, np.integer, np.floating)):
        f = float(value)
        h.update(b"nan" if math.isnan(f) else np.float64(f).tobytes())
    elif isinstance(value, str):
        h.update(value.encode())


@dataclass
class Rollout:
    """One recorded rollout: its digest, its reference values (:data:`TOLERANCES` names the
    fields) and the traceable numpy functions it called (``tests/numerics.py``)."""

    digest: str
    values: dict[str, list]
    called: frozenset[str]


def rollout(scenario: str, overrides: dict, steps: int = 200, seed: int = 7,
            start_step: int = 0, keys: tuple[str, ...] | None = None) -> Rollout:
    """Run ``steps`` steps from ``start_step`` of a seeded episode (see module doc) and record
    its digest and reference values.

    ``keys``: hash only these info keys (default: every key whose value is a number or bool).
    """
    from uuv_env import make_env

    with Trace() as trace:
        env = make_env(scenario, **overrides)
        rng = np.random.default_rng(seed + 1000)
        obs, infos = env.reset(seed=seed)
        h = hashlib.sha256()
        values: dict[str, list] = {field: [] for field in TOLERANCES}
        signs = None
        total = start_step + steps
        for k in range(total):
            if not env.agents:
                break
            acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) * 0.3 for a in env.agents}
            obs, rew, term, trunc, infos = env.step(acts)
            if k < start_step:
                continue
            _feed(h, obs)
            _feed(h, rew)
            _feed(h, term)
            _feed(h, trunc)
            for a in sorted(infos):
                info = infos[a]
                sel = keys if keys is not None else sorted(
                    q for q, v in info.items() if isinstance(v, (int, float, bool)))
                if not info.get("formed", False):  # the reform figures are a sentinel until formed
                    sel = [q for q in sel if q not in _UNTIL_FORMED]
                _feed(h, {q: info[q] for q in sel if q in info})
            _feed(h, env.core.state.phys)
            agents = sorted(obs)
            o = np.stack([obs[a] for a in agents]).astype(np.float64)
            if signs is None:
                signs = np.where(np.random.default_rng(0).random(o.shape) < 0.5, -1.0, 1.0)
            values["reward"].append(sum(float(rew[a]) for a in agents))
            values["formation_error"].append(float(np.mean([infos[a]["formation_error"] for a in agents])))
            values["min_separation"].append(min(float(infos[a]["min_separation"]) for a in agents))
            values["obs_rms"].append(float(np.sqrt(np.mean(o * o))))
            values["obs_signed_mean"].append(float(np.mean(o * signs)))
            values["counts"].append([len(agents), sum(bool(term[a]) for a in agents),
                                     sum(bool(trunc[a]) for a in agents),
                                     sum(int(infos[a]["collisions"]) for a in agents),
                                     sum(bool(infos[a]["formed"]) for a in agents)])
        values["final_phys"] = [float(v) for v in np.asarray(env.core.state.phys).ravel()]
    return Rollout(h.hexdigest(), values, frozenset(trace.called))


def rollout_digest(scenario: str, overrides: dict, steps: int = 200, seed: int = 7,
                   start_step: int = 0, keys: tuple[str, ...] | None = None) -> str:
    """Hex digest of ``steps`` steps from ``start_step`` of a seeded episode (see module doc)."""
    return rollout(scenario, overrides, steps, seed, start_step, keys).digest


#: Info keys of v0 (those that existed before the v1 work): later additions are not hashed.
V0_INFO_KEYS = ("collisions", "formation_error", "formation_error_mean", "formed", "group",
                "min_separation", "min_separation_episode", "path_length", "path_length_rel",
                "path_length_total", "reform_path_length", "reform_path_length_rel", "reform_time",
                "slot_error", "time")


#: Info keys whose value is only meaningful once the formation has formed (NaN or any other
#: sentinel before that is not hashed).
_UNTIL_FORMED = ("reform_time", "reform_path_length", "reform_path_length_rel")


V1_INFO_KEYS = V0_INFO_KEYS + ("reassigned", "reform_trigger_time")

#: Reference fields and how they are compared: ``(rtol, atol)`` for floats, None for exact.
#: Measured over all 13 cases on one machine: numpy's SSE baseline against its AVX2 loops
#: (NPY_DISABLE_CPU_FEATURES) leaves the float64 figures unchanged and moves the float32
#: observations by one ulp of an element, their per-step summaries by at most 3.0e-7 absolute;
#: OpenBLAS's Sandybridge against its Haswell kernel moves the final state by 2.7e-20; moving
#: every result of the traced transcendental functions by one ulp moves the float64 figures by
#: at most 5.7e-14 absolute and 2e-14 relative. No event count moved. The tolerances are 30
#: times these figures for the observations and 10^4 times for the rest; a steady current of
#: 1e-6 m/s in keep-v0 moves its rewards by 1.8e-5 and fails them.
TOLERANCES: dict[str, tuple[float, float] | None] = {
    "reward": (1e-9, 1e-9),           # per step, summed over the agents
    "formation_error": (1e-9, 1e-9),  # per step, mean over the agents (m)
    "min_separation": (1e-9, 1e-9),   # per step, least over the agents (m)
    "obs_rms": (1e-6, 1e-5),          # per step, root mean square of all observations
    "obs_signed_mean": (1e-6, 1e-5),  # per step, mean of the observations times fixed signs
    "counts": None,                   # per step: agents, terminated, truncated, collisions, formed
    "final_phys": (1e-9, 1e-9),       # the physical state after the last step
}

#: Operations of the cases that no trace can see (``tests/numerics.py``, OTHER_PROBES): every
#: rollout does complex and float arithmetic; the finned vehicle of obstacle-real-v1 also takes
#: a float64 matrix-vector product through OpenBLAS (``uuv_env/finned.py``), which changes that
#: digest under another OpenBLAS kernel (OPENBLAS_CORETYPE; the other cases do not change).
UNTRACED_ALWAYS = ("arith",)
UNTRACED: dict[str, tuple[str, ...]] = {"obstacle-real-v1/default": ("blas",)}


def case_rollout(name: str) -> Rollout:
    """The pinned rollout of the v0 or v1 case ``name``."""
    if name in V0_CASES:
        sc, ov = V0_CASES[name]
        start = 1050 if name == "obstacle-v0/late" else 0
        return rollout(sc, ov, steps=200, start_step=start, keys=V0_INFO_KEYS)
    sc, ov = V1_CASES[name]
    return rollout(sc, ov, steps=200, keys=V1_INFO_KEYS)


def case_reference(run: Rollout, name: str) -> dict:
    """The reference entry of ``run``: this machine's fingerprint of what it uses, and its values."""
    return {"numerics": fingerprint(run.called | {*UNTRACED_ALWAYS, *UNTRACED.get(name, ())}),
            "values": run.values}


def compare(values: dict[str, list], reference: dict[str, list]) -> list[str]:
    """Where ``values`` leave ``reference`` by more than :data:`TOLERANCES` (empty if nowhere)."""
    problems = []
    for field, tol in TOLERANCES.items():
        got, want = np.asarray(values[field]), np.asarray(reference[field])
        if got.shape != want.shape:
            problems.append(f"{field}: shape {got.shape}, reference {want.shape}")
            continue
        if tol is None:
            bad = np.argwhere(got != want)
        else:
            rtol, atol = tol
            bad = np.argwhere(~(np.abs(got - want) <= atol + rtol * np.abs(want)))
        if bad.size:
            i = tuple(bad[0])
            problems.append(f"{field}: {len(bad)} value(s) off, first at {list(i)}: {got[i]!r}, "
                            f"reference {want[i]!r}" + ("" if tol is None else f" (rtol, atol {tol})"))
    return problems


def load_references() -> dict[str, dict]:
    return json.loads(REFERENCE_FILE.read_text()) if REFERENCE_FILE.is_file() else {}


def _write(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")


def _record(names, digest_file: Path | None) -> None:
    """Record the references of ``names`` and, with ``digest_file``, their digests; without it,
    refuse if this machine does not reproduce the pinned digests."""
    pinned = {**json.loads(DIGEST_FILE.read_text()), **json.loads(V1_DIGEST_FILE.read_text())}
    runs = {name: case_rollout(name) for name in names}
    if digest_file is None:
        off = [name for name, run in runs.items() if run.digest != pinned[name]]
        if off:
            raise SystemExit(f"this machine does not reproduce the pinned digests of {off}: "
                             "references recorded here would not belong to them")
    else:
        _write(digest_file, {name: run.digest for name, run in runs.items()})
    refs = load_references()
    refs.update({name: case_reference(run, name) for name, run in runs.items()})
    write_references(REFERENCE_FILE, {name: refs[name] for name in [*V0_CASES, *V1_CASES] if name in refs})


def write_references(path: Path, refs: dict[str, dict]) -> None:
    """``refs`` as JSON with one line per list of values and floats to 12 significant digits."""
    def one(value) -> str:
        if isinstance(value, dict):
            return "{" + ", ".join(f"{json.dumps(k)}: {one(v)}" for k, v in value.items()) + "}"
        if isinstance(value, list):
            return "[" + ",".join(one(v) for v in value) + "]"
        if isinstance(value, float):  # 12 digits: rounding stays below 1e-12 relative, far under TOLERANCES
            return json.dumps(float(f"{value:.12g}"))
        return json.dumps(value)

    lines = []
    for name, entry in refs.items():
        fields = [f'    {json.dumps(k)}: {one(v)}' for k, v in entry["values"].items()]
        lines.append(f'  {json.dumps(name)}: {{\n    "numerics": {one(entry["numerics"])},\n'
                     '    "values": {\n  ' + ",\n  ".join(fields) + "\n    }\n  }")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("{\n" + ",\n".join(lines) + "\n}\n")


if __name__ == "__main__":
    import sys

    if "--references" in sys.argv:
        _record([*V0_CASES, *V1_CASES], None)
    elif "--v1" in sys.argv:  # only when the v1 scenarios change on purpose
        _record(list(V1_CASES), V1_DIGEST_FILE)
        print(V1_DIGEST_FILE.read_text())
    else:
        _record(list(V0_CASES), DIGEST_FILE)
        print(DIGEST_FILE.read_text())
