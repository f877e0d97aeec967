"""What a model folder may say, checked before anything is built from it.

The manifest (:mod:`baselines.learning.run_files`) proves only that the files are the ones the
manifest lists; anyone who edits a folder can regenerate it. So every file is also validated on
its own terms, before a network, a buffer or an environment is allocated from it:

- ``model.json``: exactly the known keys; per algorithm the known hyper-parameters, each of its
  type and within bounds; the network (at most :data:`MAX_LAYERS` hidden layers of at most
  :data:`MAX_WIDTH` units, at most :data:`MAX_PARAMETERS` weights in all), the rollout buffer
  (PPO) and the replay buffer (SAC) within :data:`MAX_BUFFER_BYTES`; counters non-negative;
- ``config.json``: the known keys, a registered scenario and a config that ``EnvConfig``
  accepts (its error names the field), a valid residual;
- ``vecnormalize.json``: the known keys, statistics of the environment's shape, finite means,
  positive finite variances and counts, positive clips;
- ``weights.safetensors``: its header read first, and exactly the tensors of the freshly built
  model, by the names the code derives from that model (never a name taken from the file),
  each of the model's shape and dtype, every floating value finite;
- the structure of the state dicts in ``model.json``: the one the fresh model has, with the
  same integers and strings (an optimiser's parameter indices among them).

Every failure is a :class:`~baselines.learning.run_files.RunFileError` naming the file and the
field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from baselines.learning.run_files import RunFileError

__all__ = ["MODEL_FORMAT", "MODEL_KEYS", "MAX_LAYERS", "MAX_WIDTH", "MAX_PARAMETERS", "MAX_BUFFER_BYTES",
           "check_model_json", "check_sizes", "check_config_json", "check_vecnormalize", "check_structure",
           "read_weights", "check_num_envs"]

#: the ``format`` of a ``model.json`` (``baselines.learning.model_io``)
MODEL_FORMAT = "uuv-env-model/1"
MODEL_KEYS = frozenset({"format", "algo", "policy", "hyperparams", "num_envs", "normalize", "replay_buffer",
                        "counters", "state_dicts", "pytorch_variables"})
CONFIG_KEYS = frozenset({"scenario", "overrides", "config", "residual"})
VECNORMALIZE_KEYS = frozenset({"obs_rms", "ret_rms", "clip_obs", "clip_reward", "gamma", "epsilon", "norm_obs",
                               "norm_reward"})
#: hidden layers and units per layer of a network
MAX_LAYERS, MAX_WIDTH = 8, 4096
#: weights of the policy and value networks together (about 40 MB as float32, x4 with Adam)
MAX_PARAMETERS = 10_000_000
#: rollout buffer (PPO) or replay buffer (SAC) allocated when a model is built or resumed
MAX_BUFFER_BYTES = 4 * 2**30
_BIG = 2**62


def _int(where: str, value: Any, lo: int, hi: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise RunFileError(f"{where}={value!r:.80}: expected an integer in [{lo}, {hi}]")
    return value


def _num(where: str, value: Any, lo: float, hi: float, lo_open: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not lo <= value <= hi or (lo_open and value == lo):
        raise RunFileError(f"{where}={value!r:.80}: expected a finite number in "
                           f"{'(' if lo_open else '['}{lo}, {hi}]")
    return float(value)


def _bool(where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise RunFileError(f"{where}={value!r:.80}: expected true or false")
    return value


_COMMON = {"learning_rate": lambda w, v: _num(w, v, 0.0, 1.0, lo_open=True),
           "gamma": lambda w, v: _num(w, v, 0.0, 1.0), "batch_size": lambda w, v: _int(w, v, 2, 2**20),
           "log_std_init": lambda w, v: _num(w, v, -20.0, 5.0), "obs_scale": _bool,
           "net_arch": lambda w, v: _net_arch(w, v)}
HYPERPARAMS: dict[str, dict[str, Any]] = {
    "ppo": {**_COMMON, "n_steps": lambda w, v: _int(w, v, 1, 2**20),
            "n_epochs": lambda w, v: _int(w, v, 1, 1000), "gae_lambda": lambda w, v: _num(w, v, 0.0, 1.0),
            "clip_range": lambda w, v: _num(w, v, 0.0, 10.0, True),
            "ent_coef": lambda w, v: _num(w, v, 0.0, 10.0)},
    "sac": {**_COMMON, "buffer_size": lambda w, v: _int(w, v, 1, 10**9),
            "learning_starts": lambda w, v: _int(w, v, 0, _BIG), "tau": lambda w, v: _num(w, v, 0.0, 1.0, True),
            "train_freq": lambda w, v: _int(w, v, 1, 10**6),
            "gradient_steps": lambda w, v: _int(w, v, -1, 10**4)},
}


def _net_arch(where: str, value: Any) -> list[int]:
    if not isinstance(value, list) or not 1 <= len(value) <= MAX_LAYERS:
        raise RunFileError(f"{where}={value!r:.80}: expected a list of 1 to {MAX_LAYERS} layer widths")
    return [_int(f"{where}[{i}]", w, 1, MAX_WIDTH) for i, w in enumerate(value)]


def _mlp_weights(sizes: list[int]) -> int:
    return sum(a * b + b for a, b in zip(sizes, sizes[1:]))


def check_model_json(meta: Any, path: Path, defaults: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Validate ``model.json`` (parsed) without the environment; returns the hyper-parameters
    with the algorithm's defaults filled in."""
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise RunFileError(f"{path}: not a {MODEL_FORMAT} file")
    unknown, missing = sorted(set(meta) - MODEL_KEYS), sorted(MODEL_KEYS - set(meta))
    if unknown or missing:
        problems = [f"unknown key(s) {unknown}"] if unknown else []
        problems += [f"missing key(s) {missing}"] if missing else []
        raise RunFileError(f"{path}: " + "; ".join(problems))
    algo = meta["algo"]
    if algo not in HYPERPARAMS:
        raise RunFileError(f"{path}: algo={algo!r:.40}, expected one of {sorted(HYPERPARAMS)}")
    if meta["policy"] != "MlpPolicy":
        raise RunFileError(f"{path}: policy={meta['policy']!r:.40}, expected 'MlpPolicy'")
    hp = meta["hyperparams"]
    if not isinstance(hp, dict):
        raise RunFileError(f"{path}: hyperparams: expected an object, got {type(hp).__name__}")
    schema = HYPERPARAMS[algo]
    unknown = sorted(set(hp) - set(schema))
    if unknown:
        raise RunFileError(f"{path}: hyperparams: unknown key(s) {unknown} for {algo}; known: {sorted(schema)}")
    full = {**defaults[algo], **hp}
    for key, check in schema.items():
        if key in full:
            check(f"{path}: hyperparams.{key}", full[key])
    _int(f"{path}: num_envs", meta["num_envs"], 1, 2**20)
    _bool(f"{path}: normalize", meta["normalize"])
    _bool(f"{path}: replay_buffer", meta["replay_buffer"])
    counters = meta["counters"]
    if not isinstance(counters, dict) or set(counters) != {"num_timesteps", "n_updates", "episode_num"}:
        raise RunFileError(f"{path}: counters: expected num_timesteps, n_updates and episode_num")
    for key, value in counters.items():
        _int(f"{path}: counters.{key}", value, 0, _BIG)
    for key in ("state_dicts", "pytorch_variables"):
        if not isinstance(meta[key], dict):
            raise RunFileError(f"{path}: {key}: expected an object, got {type(meta[key]).__name__}")
    return full


def check_sizes(hp: dict[str, Any], algo: str, obs_dim: int, slots: int, training: bool, path: Path) -> None:
    """The network and the buffers that ``hp`` would allocate for ``slots`` SB3 slots of
    ``obs_dim`` observations, against :data:`MAX_PARAMETERS` and :data:`MAX_BUFFER_BYTES`."""
    net = [obs_dim, *hp["net_arch"]]
    weights = (2 * _mlp_weights(net) + net[-1] * 3) if algo == "ppo" else \
        (_mlp_weights(net) + net[-1] * 4 + 4 * _mlp_weights([obs_dim + 2, *hp["net_arch"], 1]))
    if weights > MAX_PARAMETERS:
        raise RunFileError(f"{path}: hyperparams.net_arch={hp['net_arch']}: about {weights:,} weights for "
                           f"{obs_dim} observations; expected at most MAX_PARAMETERS = {MAX_PARAMETERS:,}")
    if algo == "ppo":
        need, field = 4.0 * hp["n_steps"] * slots * (obs_dim + 10), "n_steps"
    else:
        rows = hp["buffer_size"] + slots
        need, field = (4.0 * rows * (2 * obs_dim + 6) if training else 0.0), "buffer_size"
    if need > MAX_BUFFER_BYTES:
        raise RunFileError(f"{path}: hyperparams.{field}={hp[field]}: its buffer for {slots} slots of "
                           f"{obs_dim} observations would take {need / 2**30:.3g} GiB; expected at most "
                           f"MAX_BUFFER_BYTES = {MAX_BUFFER_BYTES // 2**30} GiB")


def check_num_envs(config: Any, num_envs: int, path: Path) -> None:
    """``num_envs`` environments of ``config`` within the core's memory bound."""
    from uuv_env.core import check_num_envs as core_check

    try:
        core_check(config, num_envs)
    except ValueError as e:
        raise RunFileError(f"{path}: {e}") from None


def check_config_json(saved: Any, path: Path) -> tuple[Any, Any]:
    """Validate ``config.json`` (parsed); returns ``(EnvConfig, ResidualSpec or None)``."""
    from uuv_env import list_scenarios

    from baselines.learning.residual import ResidualSpec
    from baselines.learning.run_config import config_from_dict

    if not isinstance(saved, dict):
        raise RunFileError(f"{path}: expected an object with scenario, overrides and config")
    unknown = sorted(set(saved) - CONFIG_KEYS)
    if unknown or "config" not in saved or "scenario" not in saved:
        raise RunFileError(f"{path}: expected the keys scenario, overrides, config (and residual); "
                           f"got {sorted(saved)}")
    scenario, data = saved["scenario"], saved["config"]
    if not isinstance(scenario, str) or scenario not in list_scenarios():
        raise RunFileError(f"{path}: scenario={scenario!r:.60}: expected one of {list_scenarios()}")
    if not isinstance(data, dict) or not isinstance(saved.get("overrides", {}), dict):
        raise RunFileError(f"{path}: config and overrides: expected objects")
    if data.get("scenario", scenario) != scenario:
        raise RunFileError(f"{path}: config.scenario={data.get('scenario')!r:.60} differs from "
                           f"scenario={scenario!r}")
    try:
        config = config_from_dict(data)
    except (ValueError, TypeError) as e:
        raise RunFileError(f"{path}: config: {e}") from None
    try:
        residual = ResidualSpec.from_dict(saved["residual"]) if saved.get("residual") is not None else None
    except (ValueError, TypeError) as e:
        raise RunFileError(f"{path}: residual: {e}") from None
    return config, residual


def check_vecnormalize(data: Any, path: Path, obs_dim: int) -> None:
    """Validate ``vecnormalize.json`` (parsed) for observations of ``obs_dim`` values."""
    if not isinstance(data, dict) or set(data) != VECNORMALIZE_KEYS:
        got = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise RunFileError(f"{path}: expected the keys {sorted(VECNORMALIZE_KEYS)}; got {got}")
    for name, shape in (("obs_rms", [obs_dim]), ("ret_rms", [])):
        rms = data[name]
        if not isinstance(rms, dict) or set(rms) != {"mean", "var", "count", "shape"}:
            raise RunFileError(f"{path}: {name}: expected mean, var, count and shape")
        if rms["shape"] != shape:
            raise RunFileError(f"{path}: {name}.shape={rms['shape']!r:.60}: the environment needs {shape}")
        size = int(np.prod(shape)) if shape else 1
        for key in ("mean", "var"):
            values = rms[key] if shape else [rms[key]]
            finite = isinstance(values, list) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values)
            if not finite or len(values) != size:
                raise RunFileError(f"{path}: {name}.{key}: expected {size} finite number(s)")
            if key == "var" and min(values) <= 0.0:
                raise RunFileError(f"{path}: {name}.var: {min(values)!r} at index {values.index(min(values))}; "
                                   "expected positive variances")
        _num(f"{path}: {name}.count", rms["count"], 0.0, 1e18, lo_open=True)
    _num(f"{path}: clip_obs", data["clip_obs"], 0.0, 1e9, lo_open=True)
    _num(f"{path}: clip_reward", data["clip_reward"], 0.0, 1e9, lo_open=True)
    _num(f"{path}: gamma", data["gamma"], 0.0, 1.0)
    _num(f"{path}: epsilon", data["epsilon"], 0.0, 1.0, lo_open=True)
    _bool(f"{path}: norm_obs", data["norm_obs"])
    _bool(f"{path}: norm_reward", data["norm_reward"])


def check_structure(got: Any, want: Any, where: str, depth: int = 0) -> None:
    """``got`` (a state-dict structure from ``model.json``) has the shape of ``want`` (the fresh
    model's): the same keys, lengths and tensor names, equal integers, strings and flags; floats
    may differ (a learning rate that a schedule changed) but must be finite."""
    if depth > 16:
        raise RunFileError(f"{where}: nested deeper than the model's state")
    if isinstance(want, dict):
        if not isinstance(got, dict) or set(got) != set(want):
            extra = sorted(set(got) - set(want))[:3] if isinstance(got, dict) else type(got).__name__
            raise RunFileError(f"{where}: does not match the model's state (expected keys "
                               f"{sorted(want)[:4]}..., got {extra})")
        for k in want:
            check_structure(got[k], want[k], f"{where}.{k}", depth + 1)
    elif isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            raise RunFileError(f"{where}: expected a list of {len(want)}")
        for i, (g, w) in enumerate(zip(got, want)):
            check_structure(g, w, f"{where}[{i}]", depth + 1)
    elif isinstance(want, float) and not isinstance(want, bool):
        if not (isinstance(got, (int, float)) and not isinstance(got, bool) and math.isfinite(got)):
            raise RunFileError(f"{where}={got!r:.60}: expected a finite number")
    elif got != want or type(got) is not type(want):
        raise RunFileError(f"{where}={got!r:.60}: expected {want!r:.60}")


def read_weights(path: Path, expected: dict[str, Any]) -> dict[str, Any]:
    """The tensors of ``path``, after checking its header against ``expected`` (name -> the
    fresh model's tensor): the same names, shapes and dtypes; then every float finite and the
    optimisers' step counts and second moments non-negative."""
    import torch
    from safetensors import SafetensorError, safe_open

    want_bytes = sum(t.numel() * t.element_size() for t in expected.values())
    size = path.stat().st_size if path.is_file() else -1
    if size < 0:
        raise RunFileError(f"{path} is missing")
    if size > want_bytes + 2**20 + 256 * len(expected):
        raise RunFileError(f"{path}: {size} bytes, the model's tensors take {want_bytes}")
    try:
        with safe_open(str(path), framework="pt") as f:
            names = set(f.keys())
            if names != set(expected):
                raise RunFileError(f"{path}: tensors {sorted(names - set(expected))[:3]} are not the model's, "
                                   f"{sorted(set(expected) - names)[:3]} are missing")
            tensors = {}
            for name, like in expected.items():
                part = f.get_slice(name)
                if list(part.get_shape()) != list(like.shape):
                    raise RunFileError(f"{path}: {name}: shape {part.get_shape()}, the model's is "
                                       f"{list(like.shape)}")
                t = f.get_tensor(name)
                if t.dtype != like.dtype:
                    raise RunFileError(f"{path}: {name}: dtype {t.dtype}, the model's is {like.dtype}")
                tensors[name] = t
    except SafetensorError as e:
        raise RunFileError(f"{path}: not a readable safetensors file ({e})") from None
    for name, t in tensors.items():
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise RunFileError(f"{path}: {name}: non-finite values (NaN or inf)")
        if (name.endswith("/step") or name.endswith("/exp_avg_sq")) and bool((t < 0).any()):
            raise RunFileError(f"{path}: {name}: negative values")
    return tensors
