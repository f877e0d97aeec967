"""EnvConfig <-> JSON for run folders (``config.json``), and ``--set KEY=VALUE`` parsing."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np

from uuv_env.config import EnvConfig
from uuv_env.dynamics import VehicleParams

__all__ = ["config_to_dict", "config_from_dict", "parse_overrides", "jsonable", "tuples"]


def config_to_dict(config: EnvConfig) -> dict[str, Any]:
    """Every field of ``config`` as JSON-safe data (tuples become lists; VehicleParams a dict)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if isinstance(value, VehicleParams):
            value = {"VehicleParams": dataclasses.asdict(value)}
        elif f.name == "planner" and not isinstance(value, str):
            raise ValueError(f"config.planner={value!r}: only a registered planner name can be "
                             "saved; register the planner (uuv_env.planning.register_planner)")
        out[f.name] = _jsonable(value)
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return value.item()
    return value


def _tuples(value: Any) -> Any:
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def config_from_dict(data: dict[str, Any]) -> EnvConfig:
    """Inverse of :func:`config_to_dict` (lists become tuples; unknown keys raise)."""
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict) and "VehicleParams" in value:
            value = VehicleParams(**value["VehicleParams"])
        kwargs[key] = _tuples(value)
    known = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise ValueError(f"config.json has unknown key(s) {unknown}: saved by another uuv-env version?")
    return EnvConfig(**kwargs)


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["delay_time=0.5", "pinned=[0]"]`` -> dict; values are JSON if they parse, else strings."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected key=value")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        out[key.strip()] = _tuples(value)
    return out


jsonable, tuples = _jsonable, _tuples
