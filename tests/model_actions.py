"""Actions of the shipped models on fixed observations, for ``tests/test_model_io.py``.

``tests/data/shipped_model_actions.json`` keeps, per model, the first action row of the
original pickled model (model.zip + vecnormalize.pkl, before conversion), and, recorded on one
machine after conversion, all 100 action rows, their SHA-256 and the fingerprint of the
CPU-dependent operations computing them (``tests/numerics.py``): the observations come from
the numpy core, the actions from a torch MLP whose float32 matrix products MKL computes with a
kernel chosen per CPU.

``python -m tests.model_actions`` records the rows, digest and fingerprint of this machine
(refusing if the rows leave the original first row by more than :data:`ACTION_ATOL`).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from tests.numerics import Trace, fingerprint

REPO = Path(__file__).resolve().parents[1]
ACTIONS_FILE = Path(__file__).parent / "data" / "shipped_model_actions.json"
MODELS = ("keep-v0", "reform-v0")

#: Largest accepted difference of an action (actions lie in [-1, 1]) from the recorded rows.
#: Measured on one machine: the same rows one at a time instead of in one batch of 100 (MKL
#: then takes another kernel) move the actions by up to 3.2e-6 (keep-v0) and 8.3e-7
#: (reform-v0); MKL's MKL_CBWR=COMPATIBLE code path by up to 1.6e-6 and 4.8e-7; numpy's SSE
#: baseline (observations one float32 ulp off) by 1.8e-6 and 2.4e-7, both together by 3.0e-6;
#: the first rows of an AVX-512 machine differ from this recording by 1.2e-7. 2e-5 is six times
#: the largest of these; keep-v0 evaluated without its normalisation, with reform-v0's, or
#: reform-v0 in its place is off by more than 1.9.
ACTION_ATOL = 2e-5


def shipped_actions(name: str) -> tuple[np.ndarray, frozenset[str]]:
    """The float32 actions of ``models/<name>`` on its 100 sampled observations (torch on one
    thread), and the numpy functions traced while loading, sampling and predicting. The path
    is relative to the current directory, as a user would give it."""
    import torch

    from baselines.learning.model_io import predict_rows, sample_observations
    from baselines.learning.train import load_trained

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the fingerprint's probe: MKL may split products per thread count
    try:
        with Trace() as trace:
            model, config, stats = load_trained(f"models/{name}")
            actions = predict_rows(model, stats, sample_observations(config, 100)).astype(np.float32)
    finally:
        torch.set_num_threads(threads)
    return actions, frozenset(trace.called)


def actions_sha256(actions: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(actions, np.float32).tobytes()).hexdigest()


def _record() -> None:
    import os

    data = json.loads(ACTIONS_FILE.read_text())
    os.chdir(REPO)
    for name in MODELS:
        actions, called = shipped_actions(name)
        off = np.abs(actions[0] - np.asarray(data[name]["actions_first_row"], np.float32)).max()
        if off > ACTION_ATOL:
            raise SystemExit(f"{name}: first row {off:.2e} from the original model's")
        data[name].update(actions_sha256=actions_sha256(actions),
                          numerics=fingerprint(called | {"arith", "torch"}),
                          actions=[[float(a) for a in row] for row in actions])
    lines = []
    for name, entry in data.items():
        rows = ",\n      ".join(json.dumps(row) for row in entry["actions"])
        head = "".join(f"    {json.dumps(k)}: {json.dumps(v)},\n" for k, v in entry.items() if k != "actions")
        lines.append(f'  {json.dumps(name)}: {{\n{head}    "actions": [\n      {rows}\n    ]\n  }}')
    ACTIONS_FILE.write_text("{\n" + ",\n".join(lines) + "\n}\n")


if __name__ == "__main__":
    _record()
