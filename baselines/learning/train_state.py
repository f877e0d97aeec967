"""What a checkpoint needs beyond the model for an exact resume, written without pickle.

A resumed run ends on the same timesteps, update count and weights as the uninterrupted run
only if it continues from the very state the uninterrupted run had at that point. Besides the
weights and optimisers (``model.json`` / ``weights.safetensors``) that is:

- the random generators: torch's CPU generator (action sampling), numpy's global generator
  (PPO's minibatch permutation, SAC's replay sampling), Python's ``random``, and the action
  space's generator (SAC's random actions before ``learning_starts``);
- SB3's own loop state: the last observation (normalised and, with VecNormalize, original),
  which slots start an episode, and the episode-statistics window;
- the training environment mid-episode: every array, number and generator of the vector-env
  stack (``VecNormalize`` statistics and discounted returns, ``VecMonitor`` episode sums,
  ``UUVVecEnv``, its core, channel, plant, sonar, events, the residual's scripted baseline).

The environment's state is read by walking the live objects of the stack (this package's and
``uuv_env``'s classes and SB3's vector-env wrappers), never by names from a file: restoring
walks a freshly built stack of the same config the same way, and the file must hold exactly
the paths that walk finds, with the same kinds, dtypes and shapes. Arrays go into
``train_state.safetensors`` as raw bytes (their dtype comes from the fresh object, or from a
short list of plain numeric dtypes), everything else into ``train_state.json``. Anything else
fails as a :class:`~baselines.learning.run_files.RunFileError` naming the file and the path.
"""

from __future__ import annotations

import collections
import dataclasses
import random
import types
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from baselines.learning.run_files import RunFileError, atomic_write_json, atomic_write_with, read_json

__all__ = ["STATE_JSON", "STATE_TENSORS", "STATE_FORMAT", "save_train_state", "load_train_state",
           "has_train_state"]

STATE_JSON = "train_state.json"
STATE_TENSORS = "train_state.safetensors"
STATE_FORMAT = "uuv-env-train-state/1"

#: modules whose objects are walked into (everything else is skipped or refused)
_OWN = ("uuv_env", "baselines", "stable_baselines3.common.vec_env", "stable_baselines3.common.running_mean_std")
#: attributes never walked: SB3's copy of every class member, and the render window
_SKIP_NAMES = frozenset({"class_attributes", "_renderer"})
_DTYPES = frozenset({"bool", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
                     "float16", "float32", "float64", "complex64", "complex128"})
_SCALARS = (bool, int, float, str, type(None))


def _own(obj: Any) -> bool:
    mod = type(obj).__module__ or ""
    return any(mod == m or mod.startswith(m + ".") for m in _OWN)


def _skippable(value: Any) -> bool:
    """Values that are code or immutable configuration, rebuilt from the config on load."""
    if isinstance(value, (types.FunctionType, types.BuiltinFunctionType, types.MethodType, types.ModuleType,
                          type, property, partial, slice, range, np.dtype)) \
            or (callable(value) and not _own(value)):
        return True
    if isinstance(value, (tuple, frozenset)) and value and all(_skippable(v) for v in value):
        return True
    if isinstance(value, dict) and value and all(_skippable(v) for v in value.values()):
        return True
    if dataclasses.is_dataclass(value) and not isinstance(value, type) and value.__dataclass_params__.frozen:
        return True
    mod = type(value).__module__ or ""
    return mod.startswith("gymnasium.spaces") or mod.startswith("numba")


class _Walker:
    """Collects the leaves (path -> value) of an object graph in a fixed order."""

    def __init__(self) -> None:
        self.leaves: dict[str, Any] = {}
        self.places: dict[str, tuple[Any, Any]] = {}  # path -> (container, key)
        self.seen: dict[int, str] = {}

    def object(self, obj: Any, path: str) -> None:
        if id(obj) in self.seen:
            self.leaves[path] = ("alias", self.seen[id(obj)])
            return
        self.seen[id(obj)] = path
        for name in sorted(vars(obj)):
            if name in _SKIP_NAMES:
                continue
            self.value(getattr(obj, name), f"{path}.{name}", obj, name)

    def value(self, value: Any, path: str, parent: Any, key: Any) -> None:
        if _skippable(value):
            return
        if isinstance(value, np.ndarray) or isinstance(value, np.random.Generator):
            if id(value) in self.seen:
                self.leaves[path] = ("alias", self.seen[id(value)])
                return
            self.seen[id(value)] = path
            self.leaves[path], self.places[path] = value, (parent, key)
        elif _own(value) and not isinstance(value, (list, tuple, dict)):
            self.object(value, path)
        elif isinstance(value, (list, tuple, dict, collections.deque)) and _holds_structure(value):
            items = value.items() if isinstance(value, dict) else enumerate(value)
            for k, v in items:
                if not isinstance(k, (str, int)):
                    raise TypeError(f"{path}: key {k!r} of type {type(k).__name__}")
                self.value(v, f"{path}[{k!r}]", value, k)
        else:
            _check_data(value, path)
            self.leaves[path], self.places[path] = ("data", value), (parent, key)


def _holds_structure(container: Any) -> bool:
    values = container.values() if isinstance(container, dict) else container
    return any(isinstance(v, np.random.Generator) or (_own(v) and not _skippable(v)) for v in values)


def _check_data(value: Any, path: str) -> None:
    if isinstance(value, (_SCALARS, np.generic, np.ndarray)):
        return
    if isinstance(value, (list, tuple, collections.deque)):
        for i, v in enumerate(value):
            _check_data(v, f"{path}[{i}]")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, (str, int)):
                raise TypeError(f"{path}: key {k!r} of type {type(k).__name__}")
            _check_data(v, f"{path}[{k!r}]")
        return
    raise TypeError(f"{path}: a {type(value).__module__}.{type(value).__name__} is not state this "
                    "module can save")


# ------------------------------------------------------------------ encode / decode plain data
def _encode(value: Any, arrays: dict[str, np.ndarray], key: str) -> Any:
    if isinstance(value, np.ndarray):
        arr = np.ascontiguousarray(value)
        arrays[key] = arr.reshape(-1).view(np.uint8) if arr.size else np.zeros(0, np.uint8)
        return {"nd": key, "dtype": arr.dtype.name, "shape": list(arr.shape)}
    if isinstance(value, np.generic):
        return {"np": value.dtype.name, "v": value.item()}
    if isinstance(value, _SCALARS):
        return value
    if isinstance(value, collections.deque):
        return {"deque": [_encode(v, arrays, f"{key}/{i}") for i, v in enumerate(value)],
                "maxlen": value.maxlen}
    if isinstance(value, tuple):
        return {"tuple": [_encode(v, arrays, f"{key}/{i}") for i, v in enumerate(value)]}
    if isinstance(value, list):
        return [_encode(v, arrays, f"{key}/{i}") for i, v in enumerate(value)]
    return {"dict": [[k, _encode(v, arrays, f"{key}/{k}")] for k, v in value.items()]}


def _array(node: dict, arrays: dict[str, np.ndarray], where: str) -> np.ndarray:
    dtype, shape, name = node.get("dtype"), node.get("shape"), node.get("nd")
    if dtype not in _DTYPES or not isinstance(shape, list) \
            or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
        raise RunFileError(f"{where}: an array with dtype {dtype!r} and shape {shape!r}")
    raw = arrays.get(name) if isinstance(name, str) else None
    count = int(np.prod(shape)) if shape else 1
    if raw is None or raw.dtype != np.uint8 or raw.size != count * np.dtype(dtype).itemsize:
        raise RunFileError(f"{where}: its bytes in {STATE_TENSORS} are missing or do not fit {dtype}{shape}")
    return raw.view(dtype).reshape(shape).copy()


def _decode(node: Any, arrays: dict[str, np.ndarray], where: str, depth: int = 0) -> Any:
    if depth > 32:
        raise RunFileError(f"{where}: nested deeper than 32 levels")
    if isinstance(node, _SCALARS):
        return node
    if isinstance(node, list):
        return [_decode(v, arrays, f"{where}[{i}]", depth + 1) for i, v in enumerate(node)]
    if not isinstance(node, dict):
        raise RunFileError(f"{where}: unexpected {type(node).__name__}")
    if "nd" in node:
        return _array(node, arrays, where)
    if "np" in node:
        if node["np"] not in _DTYPES or not isinstance(node.get("v"), (bool, int, float)):
            raise RunFileError(f"{where}: a numpy scalar {node['np']!r}")
        return np.dtype(node["np"]).type(node["v"])
    if "tuple" in node and isinstance(node["tuple"], list):
        return tuple(_decode(v, arrays, where, depth + 1) for v in node["tuple"])
    if "deque" in node and isinstance(node["deque"], list):
        maxlen = node.get("maxlen")
        if maxlen is not None and not isinstance(maxlen, int):
            raise RunFileError(f"{where}: deque maxlen {maxlen!r}")
        return collections.deque((_decode(v, arrays, where, depth + 1) for v in node["deque"]), maxlen=maxlen)
    if "dict" in node and isinstance(node["dict"], list):
        out = {}
        for item in node["dict"]:
            if not (isinstance(item, list) and len(item) == 2 and isinstance(item[0], (str, int))):
                raise RunFileError(f"{where}: a dict item {item!r:.60}")
            out[item[0]] = _decode(item[1], arrays, f"{where}[{item[0]!r}]", depth + 1)
        return out
    raise RunFileError(f"{where}: unexpected entry {sorted(node)[:4]}")


# ------------------------------------------------------------------ global generators
def _global_rngs(arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    import torch

    arrays["rng/torch"] = torch.get_rng_state().numpy().copy()
    name, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    return {"numpy": {"name": name, "keys": keys.tolist(), "pos": int(pos), "has_gauss": int(has_gauss),
                      "cached_gaussian": float(gauss)},
            "python": {"version": version, "internal": list(internal), "gauss_next": gauss_next}}


def _set_global_rngs(saved: Any, arrays: dict[str, np.ndarray], where: str) -> None:
    import torch

    try:
        n, p = saved["numpy"], saved["python"]
        keys = np.asarray(n["keys"], dtype=np.int64)
        if n["name"] != "MT19937" or keys.shape != (624,) or keys.min() < 0 or keys.max() >= 2**32:
            raise ValueError("numpy MT19937 keys")
        state = (n["name"], keys.astype(np.uint32), int(n["pos"]), int(n["has_gauss"]),
                 float(n["cached_gaussian"]))
        internal = tuple(int(x) for x in p["internal"])
        torch_state = arrays.get("rng/torch")
        if torch_state is None or torch_state.dtype != np.uint8:
            raise ValueError("torch generator state missing")
        np.random.set_state(state)
        random.setstate((int(p["version"]), internal, p["gauss_next"]))
        torch.set_rng_state(torch.from_numpy(torch_state.copy()))
    except (KeyError, TypeError, ValueError, RuntimeError, OverflowError) as e:
        raise RunFileError(f"{where}: rng: not a generator state ({e})") from None


def _generator_state(gen: np.random.Generator) -> dict[str, Any]:
    return gen.bit_generator.state


def _set_generator(gen: np.random.Generator, state: Any, where: str) -> None:
    if not isinstance(state, dict) or state.get("bit_generator") != gen.bit_generator.state["bit_generator"]:
        raise RunFileError(f"{where}: a {gen.bit_generator.state['bit_generator']} generator state expected")
    try:
        gen.bit_generator.state = state
    except (KeyError, TypeError, ValueError, OverflowError) as e:
        raise RunFileError(f"{where}: not a generator state ({e})") from None


# ------------------------------------------------------------------ save / load
_MODEL_ARRAYS = ("_last_obs", "_last_original_obs", "_last_episode_starts")


def save_train_state(folder: Path, model: Any) -> None:
    """Write :data:`STATE_JSON` and :data:`STATE_TENSORS` of ``model`` and its env into ``folder``."""
    from safetensors.numpy import save_file

    arrays: dict[str, np.ndarray] = {}
    walker = _Walker()
    walker.object(model.env, "env")
    env = {}
    for i, (path, leaf) in enumerate(walker.leaves.items()):
        if isinstance(leaf, tuple) and leaf[0] == "alias":
            env[path] = {"alias": leaf[1]}
        elif isinstance(leaf, np.random.Generator):
            env[path] = {"generator": _generator_state(leaf)}
        elif isinstance(leaf, np.ndarray):
            env[path] = _encode(leaf, arrays, f"env/{i}")
        else:
            env[path] = {"data": _encode(leaf[1], arrays, f"env/{i}")}
    space_rng = getattr(model.action_space, "_np_random", None)
    meta = {
        "format": STATE_FORMAT,
        "rng": _global_rngs(arrays),
        "action_space_rng": None if space_rng is None else _generator_state(space_rng),
        "model": {name: _encode(getattr(model, name, None), arrays, f"model/{name}") for name in _MODEL_ARRAYS},
        "ep_info_buffer": _encode(list(model.ep_info_buffer or []), arrays, "model/ep_info"),
        "env": env,
    }
    atomic_write_with(folder / STATE_TENSORS, lambda tmp: save_file(arrays, str(tmp)))
    atomic_write_json(folder / STATE_JSON, meta)


def has_train_state(folder: Path) -> bool:
    """Whether ``folder`` (a checkpoint) holds the state of an exact resume."""
    return (Path(folder) / STATE_JSON).is_file() and (Path(folder) / STATE_TENSORS).is_file()


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as e:
        raise RunFileError(f"{path}: not a readable safetensors file ({e})") from None


def load_train_state(folder: Path, model: Any) -> None:
    """Restore what :func:`save_train_state` wrote into ``model`` and its (freshly built and
    reset) env; any mismatch raises a RunFileError naming the file and the path."""
    folder = Path(folder)
    where = folder / STATE_JSON
    meta = read_json(where)
    arrays = _read_arrays(folder / STATE_TENSORS)
    if not isinstance(meta, dict) or meta.get("format") != STATE_FORMAT:
        raise RunFileError(f"{where}: not a {STATE_FORMAT} file")
    if set(meta) != {"format", "rng", "action_space_rng", "model", "ep_info_buffer", "env"}:
        raise RunFileError(f"{where}: keys {sorted(meta)}, expected format, rng, action_space_rng, model, "
                           "ep_info_buffer, env")
    walker = _Walker()
    walker.object(model.env, "env")
    saved = meta["env"]
    if not isinstance(saved, dict) or set(saved) != set(walker.leaves):
        missing = sorted(set(walker.leaves) - set(saved or {}))[:3]
        extra = sorted(set(saved or {}) - set(walker.leaves))[:3] if isinstance(saved, dict) else []
        raise RunFileError(f"{where}: env: the saved environment state does not fit this environment "
                           f"(missing {missing}, unknown {extra})")
    for path, leaf in walker.leaves.items():
        node, at = saved[path], f"{where}: env: {path}"
        if not isinstance(node, dict):
            raise RunFileError(f"{at}: unexpected {type(node).__name__}")
        if isinstance(leaf, tuple) and leaf[0] == "alias":
            if node.get("alias") != leaf[1]:
                raise RunFileError(f"{at}: expected the alias of {leaf[1]}")
            continue
        parent, key = walker.places[path]
        if isinstance(leaf, np.random.Generator):
            _set_generator(leaf, node.get("generator"), at)
            continue
        if "nd" in node:  # arrays are copied in place when they fit, so views of them stay valid
            value = _array(node, arrays, at)
            if isinstance(leaf, np.ndarray) and value.shape == leaf.shape and value.dtype == leaf.dtype \
                    and leaf.flags.writeable:
                np.copyto(leaf, value)
                continue
        elif "data" in node:  # plain data (numbers, strings, lists; a numpy scalar where an array was)
            value = _decode(node["data"], arrays, at)
        else:
            raise RunFileError(f"{at}: an array or plain data expected")
        if isinstance(parent, (list, dict)):
            parent[key] = value
        elif isinstance(parent, tuple):
            raise RunFileError(f"{at}: cannot be replaced inside a tuple")
        else:
            setattr(parent, key, value)
    _set_global_rngs(meta["rng"], arrays, where)
    space_rng = meta["action_space_rng"]
    if space_rng is not None:
        model.action_space.seed(0)  # creates the generator whose state is then replaced
        _set_generator(model.action_space._np_random, space_rng, f"{where}: action_space_rng")
    for name in _MODEL_ARRAYS:
        node = meta["model"].get(name) if isinstance(meta["model"], dict) else None
        value = _decode(node, arrays, f"{where}: model: {name}")
        if value is not None and not isinstance(value, np.ndarray):
            raise RunFileError(f"{where}: model: {name}: an array expected")
        setattr(model, name, value)
    if model._last_obs is None or np.shape(model._last_obs)[0] != model.env.num_envs:
        raise RunFileError(f"{where}: model: _last_obs does not fit {model.env.num_envs} slots")
    buffer = _decode(meta["ep_info_buffer"], arrays, f"{where}: ep_info_buffer")
    model.ep_info_buffer = collections.deque(buffer if isinstance(buffer, list) else [],
                                             maxlen=model._stats_window_size)
    model.ep_success_buffer = collections.deque(maxlen=model._stats_window_size)
