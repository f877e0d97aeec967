"""uuv-env: formation control of underwater vehicles under acoustic delay (PettingZoo/Gymnasium).

Public API::

    from uuv_env import make_env, list_scenarios, EnvConfig
    env = make_env("keep-v2", delay="constant", delay_time=0.5, packet_loss=0.1)
"""

from __future__ import annotations

from typing import Any

from .config import EnvConfig
from .env import UUVFormationEnv, make_config
from .scenarios import DEFAULT_SCENARIO, list_scenarios

__version__ = "0.1.0"

__all__ = ["make_env", "make_config", "list_scenarios", "EnvConfig", "UUVFormationEnv", "__version__",
           "DEFAULT_SCENARIO"]


def make_env(scenario: str = DEFAULT_SCENARIO, **overrides: Any) -> UUVFormationEnv:
    """The PettingZoo parallel env of ``scenario`` with config ``overrides``.

    With no arguments it builds ``keep-v2`` (:data:`DEFAULT_SCENARIO`) on its defaults.
    Overrides are :class:`EnvConfig` fields (``num_vehicles``, ``delay``, ``delay_time``,
    ``packet_loss``, ``max_cycles``, ``render_mode``, ...); an unknown key raises ``ValueError``
    listing the known ones.
    """
    return UUVFormationEnv(scenario, **overrides)


def make_vec_env(scenario: str = DEFAULT_SCENARIO, num_envs: int = 8, seed: int | None = None,
                 **overrides: Any):
    """SB3 VecEnv of ``num_envs`` x N slots (lazy: needs the ``rl`` extra); see :mod:`uuv_env.vector`.

    Without the ``rl`` extra it raises :class:`uuv_env.extras.MissingExtraError` (an ImportError)
    saying what to install.
    """
    from .extras import require_rl

    require_rl("uuv_env.make_vec_env", ("stable_baselines3",))
    from .vector import make_vec_env as _make_vec_env
    return _make_vec_env(scenario, num_envs, seed, **overrides)


__all__ += ["make_vec_env"]
