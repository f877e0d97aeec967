"""A model format that cannot run code: safetensors for tensors, JSON for everything else.

A *model folder* (a finished run of ``baselines.learning.train``, or one of its ``checkpoints/step_K``)
holds::

    config.json                  scenario, overrides and the full EnvConfig
    model.json                   format, algorithm, hyper-parameters, step counters, and the
                                 structure of every state dict (tensors by name)
    weights.safetensors          every tensor: policy, optimisers, SAC's entropy coefficient
    vecnormalize.json            normalisation statistics (mean, var, count, clip) if used
    replay_buffer.safetensors    SAC's replay buffer, when asked for
    manifest.json                SHA-256 of each file (``baselines.learning.run_files``)

Loading reads JSON and safetensors only: nothing is unpickled. The model is rebuilt from the
algorithm and hyper-parameters on an environment of the saved config, then its state dicts are
loaded with ``exact_match``. Legacy SB3 files (``model.zip`` is cloudpickled, ``*.pkl`` is a
pickle: loading either can run arbitrary code) load only with ``trust=True`` and otherwise raise
:class:`UntrustedModelError`. ``python -m baselines.learning.model_io convert DIR --trust-pickle``
rewrites a legacy run folder into this format and checks that the converted model gives the
same actions as the original on 100 observations.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from baselines.learning.model_schema import MODEL_FORMAT
from baselines.learning.run_files import (RunFileError, atomic_write_json, atomic_write_with, read_json,
                                          verify_manifest, write_manifest)

__all__ = ["MODEL_FORMAT", "UntrustedModelError", "save_model_folder", "load_model_folder",
           "load_legacy", "vecnormalize_to_dict", "vecnormalize_from_dict", "is_model_folder",
           "is_legacy_folder", "convert_legacy", "main"]

ALGOS = ("ppo", "sac")


class UntrustedModelError(RunFileError):
    """A pickle-based file was about to be loaded without ``trust=True``."""


def untrusted(path: Path) -> UntrustedModelError:
    """The error for loading the pickle-based ``path`` without trust."""
    return UntrustedModelError(
        f"{path}: SB3 .zip and .pkl files are pickles, and unpickling can run arbitrary code. "
        "Load it only if you trust its origin: trust=True (command line: --trust-pickle), or "
        "convert it once with `python -m baselines.learning.model_io convert DIR --trust-pickle`")


# ------------------------------------------------------------------ state dicts <-> JSON + tensors
def _encode(value: Any, key: str, tensors: dict[str, Any]) -> Any:
    import torch

    if isinstance(value, torch.Tensor):
        tensors[key] = value.detach().cpu().clone().contiguous()
        return {"__tensor__": key}
    if isinstance(value, dict):
        if all(isinstance(k, str) and not k.startswith("__") for k in value):
            return {k: _encode(v, f"{key}/{k}", tensors) for k, v in value.items()}
        return {"__items__": [[_encode(k, f"{key}/k{i}", tensors), _encode(v, f"{key}/{i}", tensors)]
                              for i, (k, v) in enumerate(value.items())]}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v, f"{key}/{i}", tensors) for i, v in enumerate(value)]}
    if isinstance(value, list):
        return [_encode(v, f"{key}/{i}", tensors) for i, v in enumerate(value)]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"{key}: cannot store a {type(value).__name__} without pickle")


def _decode(value: Any, tensors: dict[str, Any]) -> Any:
    if isinstance(value, list):
        return [_decode(v, tensors) for v in value]
    if isinstance(value, dict):
        if "__tensor__" in value:
            return tensors[value["__tensor__"]]
        if "__tuple__" in value:
            return tuple(_decode(v, tensors) for v in value["__tuple__"])
        if "__items__" in value:
            return {_decode(k, tensors): _decode(v, tensors) for k, v in value["__items__"]}
        return {k: _decode(v, tensors) for k, v in value.items()}
    return value


# ------------------------------------------------------------------ normalisation statistics
def vecnormalize_to_dict(vn: Any) -> dict[str, Any]:
    """The statistics and settings of a ``VecNormalize`` as JSON-safe data (exact floats)."""
    def rms(r: Any) -> dict[str, Any]:
        return {"mean": np.asarray(r.mean, np.float64).tolist(), "var": np.asarray(r.var, np.float64).tolist(),
                "count": float(r.count), "shape": list(np.shape(r.mean))}

    return {"obs_rms": rms(vn.obs_rms), "ret_rms": rms(vn.ret_rms), "clip_obs": float(vn.clip_obs),
            "clip_reward": float(vn.clip_reward), "gamma": float(vn.gamma), "epsilon": float(vn.epsilon),
            "norm_obs": bool(vn.norm_obs), "norm_reward": bool(vn.norm_reward)}


def vecnormalize_from_dict(data: dict[str, Any], venv: Any, training: bool = False) -> Any:
    """A ``VecNormalize`` around ``venv`` with the statistics of :func:`vecnormalize_to_dict`
    (``training=False`` and ``norm_reward=False`` unless ``training``)."""
    from stable_baselines3.common.vec_env import VecNormalize

    vn = VecNormalize(venv, training=training, norm_obs=bool(data["norm_obs"]),
                      norm_reward=bool(data["norm_reward"]) and training, clip_obs=data["clip_obs"],
                      clip_reward=data["clip_reward"], gamma=data["gamma"], epsilon=data["epsilon"])
    for name in ("obs_rms", "ret_rms"):
        r, saved = getattr(vn, name), data[name]
        mean = np.asarray(saved["mean"], np.float64).reshape(saved["shape"])
        if mean.shape != np.shape(r.mean):
            raise RunFileError(f"vecnormalize.json: {name} has shape {mean.shape}, the environment "
                               f"needs {np.shape(r.mean)}")
        r.mean, r.var = mean, np.asarray(saved["var"], np.float64).reshape(saved["shape"])
        r.count = float(saved["count"])
    return vn


# ------------------------------------------------------------------ save
def save_model_folder(folder: Path, model: Any, algo: str, hyperparams: dict[str, Any],
                      config_json: dict[str, Any], num_envs: int, vecnormalize: Any = None,
                      replay_buffer: bool = False, extra: dict[str, Any] | None = None,
                      train_state: bool = False) -> Path:
    """Write ``model`` (and normalisation, optionally SAC's replay buffer) into ``folder`` in
    the format of the module docstring, then its manifest. ``extra`` adds JSON files
    (name -> object), e.g. ``train_info.json``; ``train_state`` adds the generators and the
    environment's state of an exact resume (:mod:`baselines.learning.train_state`)."""
    from safetensors.torch import save_file

    folder = Path(folder)
    state_names, var_names = model._get_torch_save_params()
    tensors: dict[str, Any] = {}
    params = model.get_parameters()
    structure = {name: _encode(params[name], name, tensors) for name in state_names}
    variables = {}
    for name in var_names:
        obj = model
        for part in name.split("."):
            obj = getattr(obj, part)
        variables[name] = _encode(obj, f"var:{name}", tensors)
    meta = {"format": MODEL_FORMAT, "algo": algo, "policy": "MlpPolicy", "hyperparams": hyperparams,
            "num_envs": int(num_envs), "normalize": vecnormalize is not None,
            "replay_buffer": bool(replay_buffer and getattr(model, "replay_buffer", None) is not None),
            "counters": {"num_timesteps": int(model.num_timesteps), "n_updates": int(model._n_updates),
                         "episode_num": int(model._episode_num)},
            "state_dicts": structure, "pytorch_variables": variables}
    atomic_write_json(folder / "config.json", config_json)
    atomic_write_with(folder / "weights.safetensors", lambda tmp: save_file(tensors, str(tmp)))
    if vecnormalize is not None:
        atomic_write_json(folder / "vecnormalize.json", vecnormalize_to_dict(vecnormalize))
    if meta["replay_buffer"]:
        _save_replay_buffer(folder / "replay_buffer.safetensors", model.replay_buffer)
    for name, obj in (extra or {}).items():
        atomic_write_json(folder / name, obj)
    if train_state:
        from baselines.learning.train_state import save_train_state

        save_train_state(folder, model)
    atomic_write_json(folder / "model.json", meta)
    write_manifest(folder)
    return folder


_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _save_replay_buffer(path: Path, buf: Any) -> None:
    from safetensors.numpy import save_file

    size = buf.buffer_size if buf.full else buf.pos
    arrays = {k: np.ascontiguousarray(getattr(buf, k)[:size]) for k in _BUFFER_ARRAYS
              if getattr(buf, k, None) is not None}
    arrays["pos"] = np.array([buf.pos], np.int64)
    arrays["full"] = np.array([int(buf.full)], np.int64)
    atomic_write_with(path, lambda tmp: save_file(arrays, str(tmp)))


def _load_replay_buffer(path: Path, buf: Any) -> None:
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    try:
        arrays = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as e:
        raise RunFileError(f"{path}: not a readable safetensors file ({e})") from None
    unknown = sorted(set(arrays) - {*_BUFFER_ARRAYS, "pos", "full"})
    if unknown or "pos" not in arrays or "full" not in arrays:
        raise RunFileError(f"{path}: arrays {sorted(arrays)}; expected {list(_BUFFER_ARRAYS)}, pos and full")
    pos, full = arrays["pos"], arrays["full"]
    if pos.shape != (1,) or full.shape != (1,) or pos.dtype.kind not in "iu" or full.dtype.kind not in "iu" \
            or not 0 <= int(pos[0]) <= buf.buffer_size or int(full[0]) not in (0, 1):
        raise RunFileError(f"{path}: pos / full: expected a position in [0, {buf.buffer_size}] and 0 or 1")
    for k in _BUFFER_ARRAYS:
        if k in arrays and getattr(buf, k, None) is not None:
            target, saved = getattr(buf, k), arrays[k]
            if saved.shape[1:] != target.shape[1:] or len(saved) > len(target) or saved.dtype != target.dtype:
                raise RunFileError(f"{path}: {k} has shape {saved.shape} ({saved.dtype}), the buffer "
                                   f"{target.shape} ({target.dtype})")
            if saved.dtype.kind == "f" and not np.all(np.isfinite(saved)):
                raise RunFileError(f"{path}: {k}: non-finite values (NaN or inf)")
            target[:len(saved)] = saved
    buf.pos, buf.full = int(pos[0]), bool(full[0])


# ------------------------------------------------------------------ load
def is_model_folder(path: Path) -> bool:
    """Whether ``path`` is a folder in this format (``model.json`` + ``config.json``)."""
    return (Path(path) / "model.json").is_file() and (Path(path) / "config.json").is_file()


def is_legacy_folder(path: Path) -> bool:
    """Whether ``path`` holds a legacy SB3 run (``model.zip`` + ``config.json``)."""
    return (Path(path) / "model.zip").is_file() and (Path(path) / "config.json").is_file()


def _attribute(model: Any, name: str) -> Any:
    """The model's attribute ``name`` (dotted), for the names SB3 itself lists in
    ``_get_torch_save_params`` (never a name read from a file)."""
    obj = model
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def _prime_optimizers(model: Any, state_names: list[str]) -> None:
    """Give every optimiser of ``model`` the per-parameter state of one step without moving
    any parameter (zero gradients: Adam's update is then exactly zero), so that the fresh
    model's state dicts have the structure of a trained one's."""
    import torch

    for name in state_names:
        opt = _attribute(model, name)
        if not isinstance(opt, torch.optim.Optimizer):
            continue
        for group in opt.param_groups:
            for p in group["params"]:
                p.grad = torch.zeros_like(p)
        opt.step()
        opt.zero_grad(set_to_none=True)


def _tensor_names(structure: Any) -> list[str]:
    """The ``__tensor__`` names in an encoded (and validated) structure."""
    if isinstance(structure, list):
        return [n for v in structure for n in _tensor_names(v)]
    if isinstance(structure, dict):
        if "__tensor__" in structure:
            return [structure["__tensor__"]]
        return [n for v in structure.values() for n in _tensor_names(v)]
    return []


def load_model_folder(folder: Path, num_envs: int = 1, venv: Any = None, training: bool = False,
                      load_replay_buffer: bool = False, tensorboard_log: str | None = None):
    """Load a model folder; returns ``(model, config, vecnormalize)``. Every file is checked
    before anything is built from it (:mod:`baselines.learning.model_schema`, then the
    manifest); any problem is a :class:`RunFileError` naming the file and the field.

    ``venv``: the vector env to bind (default ``VecMonitor(UUVVecEnv(config, num_envs))``);
    the normalisation wraps it when the folder has it (``training`` keeps updating it).
    Without ``training`` SAC gets a one-transition replay buffer (evaluation needs none).
    """
    import torch
    from stable_baselines3.common.vec_env import VecMonitor

    from uuv_env.observations import ObservationLayout
    from uuv_env.vector import UUVVecEnv

    from baselines.learning import model_schema as schema
    from baselines.learning.algorithms import DEFAULTS
    from baselines.learning.algorithms import make_model as _make_model

    folder = Path(folder)
    mpath = folder / "model.json"
    meta = read_json(mpath)
    hp = schema.check_model_json(meta, mpath, DEFAULTS)
    algo = meta["algo"]
    required = ["model.json", "config.json", "weights.safetensors"]
    required += ["vecnormalize.json"] if meta["normalize"] else []
    required += ["replay_buffer.safetensors"] if load_replay_buffer and meta["replay_buffer"] else []
    verify_manifest(folder, required)
    config, _ = schema.check_config_json(read_json(folder / "config.json"), folder / "config.json")
    obs_dim = ObservationLayout.for_config(config).size
    if venv is None:
        schema.check_num_envs(config, num_envs, mpath)
    slots = venv.num_envs if venv is not None else num_envs * config.num_vehicles
    schema.check_sizes(hp, algo, obs_dim, slots, training, mpath)
    data = None
    if meta["normalize"]:
        data = read_json(folder / "vecnormalize.json")
        schema.check_vecnormalize(data, folder / "vecnormalize.json", obs_dim)
    if venv is None:
        venv = VecMonitor(UUVVecEnv(config=config, num_envs=num_envs))
    stats = None
    if data is not None:
        stats = vecnormalize_from_dict(data, venv, training)
        venv = stats
    if algo == "sac" and not training:
        hp["buffer_size"] = 1
    model = _make_model(algo, venv, 0, hp, tensorboard_log, config)
    state_names, var_names = model._get_torch_save_params()
    fresh: dict[str, Any] = {}
    before = {name: _encode(state, name, fresh) for name, state in model.get_parameters().items()}
    _prime_optimizers(model, state_names)  # a trained optimiser has state per parameter
    after = {name: _encode(state, name, fresh) for name, state in model.get_parameters().items()}
    want_vars = {name: _encode(_attribute(model, name), f"var:{name}", fresh) for name in var_names}
    got = meta["state_dicts"]
    if set(got) != set(state_names):
        raise RunFileError(f"{mpath}: state_dicts: keys {sorted(got)[:6]}, the {algo} model has {state_names}")
    for name in state_names:
        try:
            schema.check_structure(got[name], after[name], f"{mpath}: state_dicts.{name}")
        except RunFileError:
            schema.check_structure(got[name], before[name], f"{mpath}: state_dicts.{name}")
    schema.check_structure(meta["pytorch_variables"], want_vars, f"{mpath}: pytorch_variables")
    names = set(_tensor_names(got)) | set(_tensor_names(want_vars))
    tensors = schema.read_weights(folder / "weights.safetensors", {k: fresh[k] for k in names})
    try:
        model.set_parameters({k: _decode(v, tensors) for k, v in meta["state_dicts"].items()},
                             exact_match=True, device="cpu")
        with torch.no_grad():
            for name in var_names:
                _attribute(model, name).copy_(tensors[f"var:{name}"])
    except (KeyError, RuntimeError, ValueError) as e:
        raise RunFileError(f"{folder / 'weights.safetensors'}: does not fit the {algo} model of "
                           f"{mpath} ({e})") from None
    c = meta["counters"]
    model.num_timesteps, model._n_updates, model._episode_num = \
        int(c["num_timesteps"]), int(c["n_updates"]), int(c["episode_num"])
    if load_replay_buffer and meta["replay_buffer"]:
        _load_replay_buffer(folder / "replay_buffer.safetensors", model.replay_buffer)
    if stats is not None and not training:
        stats.training, stats.norm_reward = False, False
    return model, config, stats


def load_legacy(model_zip: Path, config: Any, vecnormalize_pkl: Path | None, trust: bool,
                algo: str | None = None, num_envs: int = 1, **load_kwargs: Any):
    """A legacy SB3 ``model.zip`` (and ``vecnormalize.pkl``): only with ``trust=True``.

    ``algo`` None: whichever of PPO / SAC loads. Returns ``(model, vecnormalize or None)``.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from uuv_env.vector import UUVVecEnv

    if not trust:
        raise untrusted(model_zip)
    classes = {"ppo": PPO, "sac": SAC}
    errors = []
    model = None
    for name in [algo] if algo else list(classes):
        try:
            model = classes[name].load(model_zip, device="cpu", **load_kwargs)
            break
        except Exception as e:  # the wrong class for this file, or a broken file
            errors.append(f"{name}: {e}")
    if model is None:
        raise RunFileError(f"{model_zip}: not a loadable SB3 PPO/SAC model ({'; '.join(errors)})")
    stats = None
    if vecnormalize_pkl is not None:
        env = load_kwargs.get("env") or VecMonitor(UUVVecEnv(config=config, num_envs=num_envs))
        stats = VecNormalize.load(str(vecnormalize_pkl), env)
        stats.training, stats.norm_reward = False, False
    return model, stats


# ------------------------------------------------------------------ conversion
def sample_observations(config: Any, count: int = 100, seed: int = 0) -> np.ndarray:
    """``count`` observation rows of ``config``'s environment under random actions (float32)."""
    from uuv_env.core import Core

    core = Core(config, 1)
    rng = np.random.default_rng(seed)
    rows = [core.reset([seed])[0]]
    while sum(len(r) for r in rows) < count:
        rows.append(core.step(rng.uniform(-1, 1, (1, config.num_vehicles, 2))).obs[0])
    return np.concatenate(rows)[:count].astype(np.float32)


def predict_rows(model: Any, stats: Any, obs: np.ndarray) -> np.ndarray:
    """Deterministic actions of ``model`` on raw observation rows (normalised by ``stats``)."""
    flat = stats.normalize_obs(obs) if stats is not None else obs
    return np.asarray(model.predict(flat, deterministic=True)[0])


def convert_legacy(folder: Path, trust: bool, remove: bool = True, check_rows: int = 100) -> dict[str, Any]:
    """Rewrite the legacy run ``folder`` (model.zip, vecnormalize.pkl) in this format, check
    that both give identical actions on ``check_rows`` observations, and (``remove``) delete
    the pickles. Returns a summary (algo, rows checked, max action difference)."""
    from baselines.learning.run_config import config_from_dict

    folder = Path(folder)
    if not trust:
        raise untrusted(folder / "model.zip")
    saved = read_json(folder / "config.json")
    info = read_json(folder / "train_info.json") if (folder / "train_info.json").is_file() else {}
    config = config_from_dict(saved["config"])
    pkl = folder / "vecnormalize.pkl"
    if info.get("normalize") and not pkl.is_file():
        raise RunFileError(f"{pkl} is missing, and {folder / 'train_info.json'} says the model was "
                           "trained with normalisation")
    model, stats = load_legacy(folder / "model.zip", config, pkl if pkl.is_file() else None, True,
                               info.get("algo"))
    algo = info.get("algo") or type(model).__name__.lower()
    hp = dict(info.get("hyperparams") or {})
    extra = {"train_info.json": info} if info else {}
    save_model_folder(folder, model, algo, hp, saved, int(info.get("num_envs", 1)), stats, extra=extra)
    obs = sample_observations(config, check_rows)
    new_model, _, new_stats = load_model_folder(folder)
    old, new = predict_rows(model, stats, obs), predict_rows(new_model, new_stats, obs)
    if old.shape != new.shape or not np.array_equal(old, new):
        raise RunFileError(f"{folder}: the converted model's actions differ from the original's "
                           f"(max |diff| {np.max(np.abs(old - new)):.3g}); pickles kept")
    if remove:
        for name in ("model.zip", "vecnormalize.pkl"):
            (folder / name).unlink(missing_ok=True)
        write_manifest(folder)
    return {"folder": str(folder), "algo": algo, "rows_checked": int(len(obs)),
            "max_abs_diff": float(np.max(np.abs(old - new))) if len(obs) else 0.0}


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.learning.model_io convert DIR... --trust-pickle [--keep-pickles]``."""
    p = argparse.ArgumentParser(prog="python -m baselines.learning.model_io",
                                description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("convert", help="rewrite legacy SB3 run folders without pickle")
    c.add_argument("folders", nargs="+", type=Path)
    c.add_argument("--trust-pickle", action="store_true", help="required: the old files are pickles")
    c.add_argument("--keep-pickles", action="store_true", help="keep model.zip and vecnormalize.pkl")
    args = p.parse_args(argv)
    for folder in args.folders:
        summary = convert_legacy(folder, args.trust_pickle, remove=not args.keep_pickles)
        print(f"converted {folder} ({summary['algo']}): identical actions on "
              f"{summary['rows_checked']} observations")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
