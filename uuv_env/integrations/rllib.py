"""RLlib multi-agent training on uuv_env, locally or on a Ray cluster (extra ``rllib``).

- :func:`env_creator` builds RLlib's ``ParallelPettingZooEnv`` around ``uuv_env.make_env``
  from a flat env config (``scenario`` plus :class:`uuv_env.EnvConfig` fields);
  :func:`register` registers it under :data:`ENV_NAME` (call it in every process that
  builds the algorithm; env runners receive the creator with the config).
- :func:`ppo_config` is a PPO config in which every vehicle maps to one shared policy
  (parameter sharing; the vehicles are interchangeable), with the number of env runners
  as a parameter, and :class:`FormationErrorCallback` adding the episode's formation error
  to the results.
- ``python -m uuv_env.integrations.rllib --address ADDRESS`` trains on a running Ray cluster
  (``ray start --head`` prints the address; ``auto`` finds a local one); without
  ``--address`` it starts a local Ray instance.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..env import UUVFormationEnv
from . import missing_extra, parse_fields, split_env_config
from .ray_cluster import ENV_OPTIONS, connect, episode_steps

try:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.callbacks.callbacks import RLlibCallback
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env
except ImportError as err:
    raise missing_extra("rllib", err) from err

__all__ = ["ENV_NAME", "ENV_OPTIONS", "SHARED_POLICY", "env_creator", "register", "ppo_config",
           "set_initial_std", "FormationErrorCallback", "formation_error_of", "main"]

#: Name under which :func:`register` registers the env creator.
ENV_NAME = "uuv_env"
#: Id of the policy (RLModule) all vehicles share.
SHARED_POLICY = "shared"
#: Result keys (under ``result["env_runners"]``) written by :class:`FormationErrorCallback`.
METRIC_MEAN, METRIC_FINAL = "uuv_formation_error_mean", "uuv_formation_error_final"


# ENV_OPTIONS (``uuv_env/integrations/ray_cluster.py``): env-config keys that are not EnvConfig
# fields: ``num_envs`` (None: one PettingZoo env; an integer: that many environments in one
# :class:`UUVBatchedMultiAgentEnv`) and ``scale_observations`` (batched env only).


def _split_options(env_config: dict[str, Any]) -> tuple[dict[str, Any], str, dict[str, Any]]:
    """``env_config`` -> (options, scenario, EnvConfig fields), every part checked."""
    config = dict(env_config)
    options = {k: config.pop(k, v) for k, v in ENV_OPTIONS.items()}
    n = options["num_envs"]
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
        raise ValueError(f"num_envs={n!r} is invalid; expected None or an integer >= 1")
    if not isinstance(options["scale_observations"], bool):
        raise TypeError(f"scale_observations={options['scale_observations']!r} is invalid; expected a bool")
    if options["scale_observations"] and n is None:
        raise ValueError("scale_observations=True needs num_envs (the batched env)")
    scenario, fields = split_env_config(config, "keep-v1")
    return options, scenario, fields


def env_creator(env_config: dict[str, Any]) -> Any:
    """The env of ``env_config`` (RLlib passes an ``EnvContext``): ``scenario`` (default
    ``keep-v1``), the :data:`ENV_OPTIONS` and :class:`uuv_env.EnvConfig` fields. Without
    ``num_envs``: ``ParallelPettingZooEnv`` of one env (every info key); with it: one
    :class:`UUVBatchedMultiAgentEnv` of that many environments."""
    options, scenario, fields = _split_options(env_config)
    if options["num_envs"] is None:
        return ParallelPettingZooEnv(UUVFormationEnv(scenario, **fields))
    from .rllib_batched import UUVBatchedMultiAgentEnv

    return UUVBatchedMultiAgentEnv(scenario, options["num_envs"], options["scale_observations"], **fields)


def register(name: str = ENV_NAME) -> str:
    """Register :func:`env_creator` with Ray Tune under ``name``; returns ``name``."""
    register_env(name, env_creator)
    return name


def _shared(agent_id: Any, *args: Any, **kwargs: Any) -> str:
    return SHARED_POLICY


class FormationErrorCallback(RLlibCallback):
    """Logs the episode-mean and final formation error (m) of every finished episode (with
    the batched env: their mean over its environments)."""

    def on_episode_end(self, *, episode: Any, metrics_logger: Any = None, **kwargs: Any) -> None:
        if metrics_logger is None:
            return
        team = _team_metrics(episode)
        if team is None:
            return
        metrics_logger.log_value(METRIC_MEAN, team[0], reduce="mean")
        metrics_logger.log_value(METRIC_FINAL, team[1], reduce="mean")


def _team_metrics(episode: Any) -> tuple[float, float] | None:
    """Mean over the vehicles' last infos of (``formation_error_mean``, ``formation_error``)
    of a finished multi-agent episode (every vehicle carries its environment's team figures,
    so this is their mean over environments); None without such infos."""
    infos = [i for i in episode.get_infos(-1).values() if isinstance(i, dict) and "formation_error_mean" in i]
    if not infos:
        return None
    return (float(np.mean([i["formation_error_mean"] for i in infos])),
            float(np.mean([i["formation_error"] for i in infos])))


def ppo_config(scenario: str = "keep-v1", *, num_env_runners: int = 1, envs_per_runner: int = 1,
               train_batch_size: int = 4000, minibatch_size: int = 512, num_epochs: int = 5,
               lr: float = 3e-4, lambda_: float | None = None, hidden: Sequence[int] | None = None,
               free_log_std: bool = False, seed: int | None = 0, **overrides: Any) -> PPOConfig:
    """PPO with one policy shared by all vehicles on ``scenario``.

    ``num_env_runners`` remote env runners (0: sample in the driver) with ``envs_per_runner``
    envs each; ``train_batch_size`` env steps per iteration (RLlib's default counting);
    ``lambda_`` the GAE lambda (None: RLlib's default, 1.0); ``hidden`` the hidden layers of
    the policy and value MLPs (None: RLlib's default); ``free_log_std``: the action's log std
    is a trainable parameter instead of a network output (what :func:`set_initial_std` needs);
    ``overrides`` are :class:`uuv_env.EnvConfig` fields and the :data:`ENV_OPTIONS`.
    """
    if not isinstance(num_env_runners, int) or num_env_runners < 0:
        raise ValueError(f"num_env_runners={num_env_runners!r} is invalid; expected an integer >= 0")
    if hidden is not None and (not hidden or any(isinstance(h, bool) or not isinstance(h, int) or h < 1
                                                 for h in hidden)):
        raise ValueError(f"hidden={hidden!r} is invalid; expected a list of integers >= 1")
    env_config = {"scenario": scenario, **overrides}
    _split_options(env_config)  # fail here, not in a remote env runner
    register()
    training: dict[str, Any] = dict(train_batch_size=train_batch_size, minibatch_size=minibatch_size,
                                    num_epochs=num_epochs, lr=lr)
    if lambda_ is not None:
        training["lambda_"] = lambda_
    model: dict[str, Any] = {"free_log_std": bool(free_log_std)}
    if hidden is not None:
        model["fcnet_hiddens"] = list(hidden)
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=env_config)
        .multi_agent(policies={SHARED_POLICY}, policy_mapping_fn=_shared)
        .env_runners(num_env_runners=num_env_runners, num_envs_per_env_runner=envs_per_runner,
                     num_cpus_per_env_runner=1)
        .training(**training)
        .rl_module(model_config=model)
        .callbacks(FormationErrorCallback)
        .debugging(seed=seed)
    )


def set_initial_std(algo: Any, std: float) -> None:
    """Set the shared policy's action std to ``std`` in every learner and env runner.

    Needs a config built with ``free_log_std=True``: RLlib's default then starts every
    action dimension at std 1, which on the +-1 action box is mostly noise.
    """
    import math

    import torch

    if not isinstance(std, (int, float)) or not 0.0 < std <= 10.0:
        raise ValueError(f"std={std!r} is invalid; expected a number in (0, 10]")

    def fill(learner: Any) -> None:
        head = learner.module[SHARED_POLICY].pi
        if not hasattr(head, "log_std"):
            raise ValueError("set_initial_std needs ppo_config(..., free_log_std=True)")
        with torch.no_grad():
            head.log_std.fill_(math.log(std))

    algo.learner_group.foreach_learner(fill)
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group,
                                       inference_only=True)


def formation_error_of(result: dict[str, Any]) -> tuple[float | None, float | None]:
    """(episode-mean, final) formation error of a ``train()`` result, None before any episode ended."""
    runners = result.get("env_runners", {})
    return runners.get(METRIC_MEAN), runners.get(METRIC_FINAL)


def main(argv: Sequence[str] | None = None) -> int:
    """Train shared-policy PPO and print the formation error after every iteration."""
    import ray

    p = argparse.ArgumentParser(prog="python -m uuv_env.integrations.rllib", description=main.__doc__)
    p.add_argument("--address", default=None,
                   help="Ray cluster address (e.g. auto, or HOST:6379); default: start Ray locally")
    p.add_argument("--scenario", default="keep-v1")
    p.add_argument("--env-runners", type=int, default=1)
    p.add_argument("--envs-per-runner", type=int, default=1)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--train-batch-size", type=int, default=None,
                   help="env steps per iteration (default: one whole episode per env of every "
                        "runner, at least 4000, so every iteration reports a formation error)")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--minibatch-size", type=int, default=512, help="env steps per minibatch")
    p.add_argument("--epochs", type=int, default=5)
    p.add_argument("--lambda", dest="lambda_", type=float, default=None, help="GAE lambda (RLlib: 1.0)")
    p.add_argument("--hidden", type=int, nargs="+", default=None, help="hidden layers of the networks")
    p.add_argument("--std-init", type=float, default=None,
                   help="initial action std (a free log-std parameter; default: RLlib's network output)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                   help="EnvConfig fields and ENV_OPTIONS, e.g. action_mode=accel num_envs=10")
    args = p.parse_args(argv)
    fields = parse_fields(args.set)
    batch = args.train_batch_size or max(4000, args.env_runners * args.envs_per_runner
                                         * episode_steps(args.scenario, fields))
    connect(ray, args.address)
    cfg = ppo_config(args.scenario, num_env_runners=args.env_runners, envs_per_runner=args.envs_per_runner,
                     train_batch_size=batch, minibatch_size=args.minibatch_size,
                     num_epochs=args.epochs, lr=args.lr, lambda_=args.lambda_,
                     hidden=args.hidden, free_log_std=args.std_init is not None, seed=args.seed,
                     **fields)
    algo = cfg.build_algo()
    if args.std_init is not None:
        set_initial_std(algo, args.std_init)
    start = time.perf_counter()
    try:
        for i in range(args.iterations):
            mean, final = formation_error_of(algo.train())
            text = "no episode finished yet" if mean is None else \
                f"episode-mean formation error {mean:.3f} m, final {final:.3f} m"
            print(f"iteration {i + 1}: {text} ({time.perf_counter() - start:.0f} s)", flush=True)
    finally:
        algo.stop()
        ray.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
