"""The tampered model folders of ``benchmarks/tamper_campaign.py``: the edits, one function per
way of breaking a folder, and :data:`CASES`, each ``(class, name, source, edit, mode,
manifest)``: the class of the case, its name, the source model it is copied from (``"ppo"`` or
``"sac"``), the edit applied to the copied folder, how the worker loads it (``"load"`` or
``"resume"``), and whether the manifest is written again after the edit (or a function that
decides it)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

# ------------------------------------------------------------------ edits
def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def _put(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(obj))


def _edit_json(name: str, fn):
    """Edit the parsed ``name`` in place with ``fn`` (its return value is ignored)."""
    def edit(folder: Path) -> None:
        data = _json(folder / name)
        fn(data)
        _put(folder / name, data)
    return edit


def _raw(name: str, text: str):
    def edit(folder: Path) -> None:
        (folder / name).write_text(text)
    return edit


def _hp(key: str, value: Any):
    return _edit_json("model.json", lambda d: d["hyperparams"].__setitem__(key, value))


def _weights(fn):
    def edit(folder: Path) -> None:
        from safetensors.torch import load_file, save_file

        tensors = load_file(str(folder / "weights.safetensors"))
        fn(tensors)
        save_file(tensors, str(folder / "weights.safetensors"))
    return edit


def _first_weight(tensors: dict) -> str:
    return next(k for k in sorted(tensors) if k.endswith("policy_net.0.weight"))


def _set_nan(tensors: dict) -> None:
    tensors[_first_weight(tensors)][0, 0] = float("nan")


def _set_inf(tensors: dict) -> None:
    tensors[_first_weight(tensors)][0, 0] = float("inf")


def _reshape(tensors: dict) -> None:
    k = _first_weight(tensors)
    tensors[k] = tensors[k].reshape(-1).clone()


def _to_double(tensors: dict) -> None:
    k = _first_weight(tensors)
    tensors[k] = tensors[k].double()


def _extra_tensor(tensors: dict) -> None:
    import torch

    tensors["policy/extra"] = torch.zeros(3)


def _drop_tensor(tensors: dict) -> None:
    del tensors[_first_weight(tensors)]


def _bytes(fn):
    def edit(folder: Path) -> None:
        p = folder / "weights.safetensors"
        p.write_bytes(fn(p.read_bytes()))
    return edit


def _huge_header(data: bytes) -> bytes:
    return (2**62).to_bytes(8, "little") + data[8:]


def _reroute(model: dict) -> None:
    sd = model["state_dicts"]["policy"]
    a, b = "mlp_extractor.policy_net.0.bias", "mlp_extractor.value_net.0.bias"
    sd[a], sd[b] = sd[b], sd[a]


def _getattr_variable(model: dict) -> None:
    model["pytorch_variables"]["policy.action_net.bias"] = {"__tensor__": "policy/value_net.bias"}


def _getattr_object(model: dict) -> None:
    model["pytorch_variables"]["env.venv"] = {"__tensor__": "policy/value_net.bias"}


def _getattr_dunder(model: dict) -> None:
    model["pytorch_variables"]["policy.__class__.__init__"] = {"__tensor__": "policy/value_net.bias"}


def _missing_tensor_name(model: dict) -> None:
    model["state_dicts"]["policy"]["value_net.bias"] = {"__tensor__": "policy/nothing"}


def _tensor_not_str(model: dict) -> None:
    model["state_dicts"]["policy"]["value_net.bias"] = {"__tensor__": 5}


def _items_junk(model: dict) -> None:
    model["state_dicts"]["policy.optimizer"]["state"] = {"__items__": [[{"a": 1}, 2]]}


def _deep(n: int) -> str:
    return "[" * n + "]" * n


def _vn(fn):
    return _edit_json("vecnormalize.json", fn)


def _cfg(fn):
    return _edit_json("config.json", fn)


def _symlink_subfolder(folder: Path) -> None:
    outside = folder.parent / f"outside-{folder.name}"
    outside.mkdir()
    (outside / "secret.txt").write_text("not part of the model")
    (folder / "sub").symlink_to(outside, target_is_directory=True)
    manifest = _json(folder / "manifest.json")
    from baselines.learning.run_files import sha256_file

    manifest["files"]["sub/secret.txt"] = {"sha256": sha256_file(outside / "secret.txt"),
                                           "bytes": (outside / "secret.txt").stat().st_size}
    _put(folder / "manifest.json", manifest)


def _symlink_file(name: str):
    def edit(folder: Path) -> None:
        outside = folder.parent / f"outside-{folder.name}-{name}"
        shutil.copy(folder / name, outside)
        (folder / name).unlink()
        (folder / name).symlink_to(outside)
    return edit


def _manifest(fn):
    return _edit_json("manifest.json", fn)


def _dotdot(m: dict) -> None:
    m["files"]["../x"] = {"sha256": "0" * 64, "bytes": 0}


def _drop_entry(m: dict) -> None:
    del m["files"]["weights.safetensors"]


def _nan_var(d: dict) -> None:
    d["obs_rms"]["var"][0] = float("nan")


#: (class, name, source model, edit, load mode, regenerate the manifest)
CASES: list[tuple[str, str, str, Any, str, bool]] = []


def _case(cls: str, name: str, edit, source: str = "ppo", mode: str = "load", manifest: bool = True) -> None:
    CASES.append((cls, name, source, edit, mode, manifest))


for _name, _edit in [
    ("not_json", _raw("model.json", "{not json")),
    ("top_level_list", _raw("model.json", "[]")),
    ("deep_nesting", _raw("model.json", _deep(100_000))),
    ("missing_hyperparams", _edit_json("model.json", lambda d: d.pop("hyperparams"))),
    ("missing_counters", _edit_json("model.json", lambda d: d.pop("counters"))),
    ("missing_state_dicts", _edit_json("model.json", lambda d: d.pop("state_dicts"))),
    ("counters_string", _edit_json("model.json", lambda d: d.__setitem__("counters", "many"))),
    ("hyperparams_list", _edit_json("model.json", lambda d: d.__setitem__("hyperparams", [1, 2]))),
    ("algo_unknown", _edit_json("model.json", lambda d: d.__setitem__("algo", "dqn"))),
    ("normalize_string", _edit_json("model.json", lambda d: d.__setitem__("normalize", "yes"))),
    ("state_dicts_list", _edit_json("model.json", lambda d: d.__setitem__("state_dicts", []))),
    ("variables_string", _edit_json("model.json", lambda d: d.__setitem__("pytorch_variables", "x"))),
    ("policy_cnn", _edit_json("model.json", lambda d: d.__setitem__("policy", "CnnPolicy"))),
    ("timesteps_negative", _edit_json("model.json", lambda d: d["counters"].__setitem__("num_timesteps", -5))),
    ("unknown_top_key", _edit_json("model.json", lambda d: d.__setitem__("extra", {"a": 1}))),
]:
    _case("model_json", _name, _edit)

for _name, _edit in [
    ("net_arch_huge", _hp("net_arch", [30000, 30000])),
    ("net_arch_string", _hp("net_arch", "64")),
    ("net_arch_negative", _hp("net_arch", [-1])),
    ("net_arch_deep", _hp("net_arch", [8] * 5000)),
    ("n_steps_huge", _hp("n_steps", 10**9)),
    ("batch_size_zero", _hp("batch_size", 0)),
    ("learning_rate_string", _hp("learning_rate", "fast")),
    ("gamma_nan", _hp("gamma", float("nan"))),
    ("log_std_huge", _hp("log_std_init", 1e308)),
    ("unknown_hyperparam", _hp("policy_kwargs", {"activation_fn": "os.system"})),
    ("num_envs_negative", _edit_json("model.json", lambda d: d.__setitem__("num_envs", -1))),
    ("num_envs_huge", _edit_json("model.json", lambda d: d.__setitem__("num_envs", 10**9))),
]:
    _case("sizes", _name, _edit)
_case("sizes", "n_steps_huge_resume", _hp("n_steps", 10**9), mode="resume")
_case("sizes", "num_envs_huge_resume", _edit_json("model.json", lambda d: d.__setitem__("num_envs", 10**9)),
      mode="resume")

for _name, _fn in [("reroute_same_shape", _reroute), ("getattr_variable", _getattr_variable),
                   ("getattr_object", _getattr_object), ("getattr_dunder", _getattr_dunder),
                   ("missing_tensor_name", _missing_tensor_name), ("tensor_name_not_str", _tensor_not_str),
                   ("items_junk", _items_junk)]:
    _case("tensor_refs", _name, _edit_json("model.json", _fn))

for _name, _edit in [
    ("nan_weight", _weights(_set_nan)), ("inf_weight", _weights(_set_inf)),
    ("reshaped", _weights(_reshape)), ("float64", _weights(_to_double)),
    ("extra_tensor", _weights(_extra_tensor)), ("missing_tensor", _weights(_drop_tensor)),
    ("truncated", _bytes(lambda b: b[: len(b) // 2])), ("garbage", _bytes(lambda b: os.urandom(len(b)))),
    ("huge_header", _bytes(_huge_header)), ("empty", _bytes(lambda b: b"")),
]:
    _case("weights", _name, _edit)

for _name, _edit in [
    ("negative_var", _vn(lambda d: d["obs_rms"]["var"].__setitem__(0, -1.0))),
    ("zero_var", _vn(lambda d: d["obs_rms"]["var"].__setitem__(0, 0.0))),
    ("nan_var", _vn(_nan_var)),
    ("nan_mean", _vn(lambda d: d["obs_rms"]["mean"].__setitem__(0, float("nan")))),
    ("short_mean", _vn(lambda d: d["obs_rms"].__setitem__("mean", d["obs_rms"]["mean"][:3]))),
    ("missing_obs_rms", _vn(lambda d: d.pop("obs_rms"))),
    ("count_negative", _vn(lambda d: d["obs_rms"].__setitem__("count", -1.0))),
    ("clip_negative", _vn(lambda d: d.__setitem__("clip_obs", -1.0))),
    ("shape_string", _vn(lambda d: d["obs_rms"].__setitem__("shape", "abc"))),
    ("var_strings", _vn(lambda d: d["obs_rms"].__setitem__("var", ["a"] * len(d["obs_rms"]["var"])))),
    ("norm_obs_string", _vn(lambda d: d.__setitem__("norm_obs", "maybe"))),
    ("deep_nesting", _raw("vecnormalize.json", _deep(100_000))),
    ("epsilon_zero", _vn(lambda d: d.__setitem__("epsilon", 0.0))),
]:
    _case("vecnormalize", _name, _edit)

for _name, _edit in [
    ("not_json", _raw("config.json", "{")),
    ("missing_config", _cfg(lambda d: d.pop("config"))),
    ("unknown_key", _cfg(lambda d: d["config"].__setitem__("warp_drive", True))),
    ("invalid_value", _cfg(lambda d: d["config"].__setitem__("num_vehicles", 1))),
    ("wrong_team_size", _cfg(lambda d: d["config"].__setitem__("num_vehicles", 4))),
    ("config_list", _cfg(lambda d: d.__setitem__("config", [1, 2]))),
    ("deep_nesting", _raw("config.json", _deep(100_000))),
    ("vehicle_params_junk", _cfg(lambda d: d["config"].__setitem__("vehicle", {"VehicleParams": {"m": "x"}}))),
    ("residual_junk", _cfg(lambda d: d.__setitem__("residual", {"base": 5, "scale": "big"}))),
    ("top_level_string", _raw("config.json", '"keep-v0"')),
]:
    _case("config_json", _name, _edit)

for _name, _edit, _regen in [
    ("symlinked_subfolder", _symlink_subfolder, False),
    ("symlinked_weights", _symlink_file("weights.safetensors"), True),
    ("symlinked_model_json", _symlink_file("model.json"), True),
    ("manifest_dotdot", _manifest(_dotdot), False),
    ("manifest_drops_weights", _manifest(_drop_entry), False),
    ("manifest_not_json", _raw("manifest.json", "{"), False),
    ("manifest_deep", _raw("manifest.json", _deep(100_000)), False),
    ("manifest_files_list", _manifest(lambda m: m.__setitem__("files", [])), False),
    ("manifest_entry_junk", _manifest(lambda m: m["files"].__setitem__("model.json", "x")), False),
]:
    _case("folder", _name, _edit, manifest=_regen)


def _sac_var(fn):
    return _edit_json("model.json", lambda d: fn(d["pytorch_variables"]))


_case("sac", "log_ent_coef_nan", _weights(lambda t: t.__setitem__(
    "var:log_ent_coef", t["var:log_ent_coef"] * float("nan"))), source="sac")
_case("sac", "buffer_size_huge_resume", _hp("buffer_size", 10**12), source="sac", mode="resume")
_case("sac", "variable_rerouted", _sac_var(lambda v: v.__setitem__(
    "log_ent_coef", {"__tensor__": "policy/actor.mu.bias"})), source="sac")
_case("sac", "train_freq_string", _hp("train_freq", "often"), source="sac", mode="resume")
_case("sac", "replay_buffer_garbage", lambda f: (f / "replay_buffer.safetensors").write_bytes(b"\x00" * 64),
      source="sac", mode="resume")
_case("sac", "replay_pos_out_of_range", lambda f: _replay_pos(f), source="sac", mode="resume")


def _replay_pos(folder: Path) -> None:
    from safetensors.numpy import load_file, save_file
    import numpy as np

    arrays = load_file(str(folder / "replay_buffer.safetensors"))
    arrays["pos"] = np.array([10**9], np.int64)
    save_file(arrays, str(folder / "replay_buffer.safetensors"))
