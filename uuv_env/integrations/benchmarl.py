"""BenchMARL tasks for the uuv_env scenarios (extra ``benchmarl``).

``UUVTask`` is a BenchMARL task enum in the style of BenchMARL's own PettingZoo tasks: each
member names a scenario (``KEEP_V1`` -> ``keep-v1``) and turns into a :class:`UUVTaskClass`
whose environments are TorchRL ``PettingZooWrapper`` views of ``uuv_env.make_env``, one
group ``"uuv"`` of N vehicles with continuous actions, and the centralised state
``env.state()`` (per vehicle slot error, world velocity, heading, body velocities; then the
reference velocity) under ``"state"``, which MAPPO's and MASAC's critics read.

The task config is a flat dict: ``scenario`` (default: the member's scenario), the two task
options of :data:`TASK_OPTIONS` and any :class:`uuv_env.EnvConfig` field::

    task = UUVTask.KEEP_V1.get_task({"action_mode": "accel", "accel_max": 0.08})

By default (``batched=True``) the environments are one vectorised
:class:`uuv_env.integrations.batched.UUVBatchedEnv` (about ten times faster than one
``PettingZooWrapper`` per environment; the infos of
:data:`uuv_env.integrations.batched.BATCHED_INFO_KEYS` only) with observations and state scaled
to O(1) (``scale_observations=True``); ``batched=False`` builds BenchMARL's usual ``SerialEnv``
of ``PettingZooWrapper`` envs with every info key and the raw observations.

``get_task(config, core_factory=f)`` (and ``make_experiment(..., core_factory=f)``) runs the
batched environments on ``f(config, num_envs)`` instead of ``make_core``, e.g. the residual core
of ``baselines/learning/residual.py`` (see :mod:`uuv_env.integrations.batched`).

BenchMARL's own config files do not list these tasks, so they are built from Python (or with
``python -m uuv_env.integrations.benchmarl``), not from BenchMARL's Hydra command line.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from typing import Any

from ..env import UUVFormationEnv, make_config
from . import missing_extra, parse_fields, split_env_config
from .batched import CoreFactory, UUVBatchedEnv

try:
    import torch
    from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig
    from benchmarl.environments.common import Task
    from benchmarl.environments.pettingzoo.common import PettingZooClass
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.experiment.callback import Callback
    from benchmarl.models.mlp import MlpConfig
    from tensordict import TensorDictBase
    from torchrl.data import Composite
    from torchrl.envs import EnvBase, PettingZooWrapper
except ImportError as err:
    raise missing_extra("benchmarl", err) from err

__all__ = ["UUVTask", "UUVTaskClass", "FormationErrorLog", "make_experiment", "episode_end_mean",
           "ALGORITHMS", "TASK_OPTIONS"]

#: Task-config keys that are not EnvConfig fields, with their defaults.
TASK_OPTIONS: dict[str, bool] = {"batched": True, "scale_observations": True}

#: Algorithms the task is set up for (all use continuous actions; MAPPO and MASAC use the state).
ALGORITHMS: dict[str, Callable[[], Any]] = {
    "mappo": MappoConfig.get_from_yaml, "ippo": IppoConfig.get_from_yaml,
    "masac": MasacConfig.get_from_yaml,
}


def _info(batch: TensorDictBase, key: str) -> tuple[Any, Any] | None:
    """``(next, <group>, info, key)`` and ``(next, <group>, done)`` of a batch, or None."""
    for group in batch.get("next").keys():
        value = batch.get(("next", group, "info", key), None)
        if value is not None:
            done = batch.get(("next", group, "done"), None)
            if done is None:  # vectorised env: one done per environment
                done = batch.get(("next", "done")).expand(value.shape)
            return value.float(), done.reshape(value.shape)
    return None


def _batch_mean(batch: TensorDictBase, key: str) -> float | None:
    """Mean of info ``key`` over a collected batch, or None if absent."""
    found = _info(batch, key)
    return None if found is None else float(found[0].mean())


def episode_end_mean(batch: TensorDictBase, key: str = "formation_error_mean") -> float | None:
    """Mean of info ``key`` over the episodes that ended in ``batch`` (None if none ended).

    With the default key: the episode-mean formation error (m) of the finished episodes.
    """
    found = _info(batch, key)
    if found is None:
        return None
    value, done = found
    return float(value[done].mean()) if bool(done.any()) else None


class UUVTaskClass(PettingZooClass):
    """A uuv_env scenario as a BenchMARL task (see the module docstring).

    Args:
        name: the :class:`UUVTask` member's name (``KEEP_V1``).
        config: the flat task config (module docstring).
        core_factory: ``core_factory(config, num_envs) -> Core`` for the batched environments
            (None: ``make_core``); needs ``batched=True``.
    """

    def __init__(self, name: str, config: dict[str, Any] | None,
                 core_factory: CoreFactory | None = None) -> None:
        super().__init__(name, dict(config or {}))
        fields = dict(self.config)
        self.options = {k: fields.pop(k, v) for k, v in TASK_OPTIONS.items()}
        for k, v in self.options.items():
            if not isinstance(v, bool):
                raise TypeError(f"task option {k}={v!r} is invalid; expected True or False")
        if self.options["scale_observations"] and not self.options["batched"]:
            raise ValueError("scale_observations=True needs batched=True (the PettingZooWrapper "
                             "envs report the raw observations); pass scale_observations=False")
        if core_factory is not None and not self.options["batched"]:
            raise ValueError("core_factory needs batched=True (the PettingZooWrapper envs build "
                             "their own core)")
        self.core_factory = core_factory
        self.scenario, self.env_fields = split_env_config(fields, _scenario_of(name))

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        """With ``batched``: one vectorised env of ``num_envs`` environments per call; else one
        env per call, which BenchMARL batches ``num_envs`` times in a ``SerialEnv``."""
        if not continuous_actions:
            raise ValueError("uuv_env tasks have continuous actions only; use an algorithm for "
                             "continuous actions (mappo, ippo, masac, ...)")
        scenario, fields = self.scenario, dict(self.env_fields)
        if self.options["batched"]:
            scale, factory = self.options["scale_observations"], self.core_factory
            return lambda: UUVBatchedEnv(scenario, num_envs, seed=seed, device=device,
                                         scale_observations=scale, core_factory=factory, **fields)

        def make() -> EnvBase:
            return PettingZooWrapper(env=UUVFormationEnv(scenario, **fields), return_state=True,
                                     categorical_actions=False, use_mask=False, seed=seed,
                                     device=device)
        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_state(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    # BenchMARL reads the specs of one environment: a vectorised env gives its unbatched ones.
    @staticmethod
    def _observation_specs(env: EnvBase) -> Composite:
        return (env.full_observation_spec_unbatched if len(env.batch_size) else env.observation_spec).clone()

    def _group_entry_spec(self, env: EnvBase, entry: str) -> Composite:
        spec = self._observation_specs(env)
        for group in self.group_map(env):
            for key in list(spec[group].keys()):
                if key != entry:
                    del spec[(group, key)]
        if "state" in spec.keys():
            del spec["state"]
        return spec

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._group_entry_spec(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return self._group_entry_spec(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        spec = self._observation_specs(env)
        return Composite({"state": spec["state"]}) if "state" in spec.keys() else None

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return (env.full_action_spec_unbatched if len(env.batch_size) else env.full_action_spec).clone()

    def max_steps(self, env: EnvBase) -> int:
        """Env steps of a full episode: decisions (``max_cycles`` control periods)."""
        cfg = make_config(self.scenario, **self.env_fields)
        return -(-int(cfg.max_cycles) // int(cfg.decision_steps))

    @staticmethod
    def env_name() -> str:
        return "uuv_env"

    @staticmethod
    def log_info(batch: TensorDictBase) -> dict[str, float]:
        """Mean team formation error (m) and slot error over the collected batch."""
        out = {}
        for key in ("formation_error", "slot_error"):
            value = _batch_mean(batch, key)
            if value is not None:
                out[f"uuv/{key}"] = value
        return out


def _scenario_of(member_name: str) -> str:
    """``KEEP_V1`` -> ``keep-v1``."""
    return member_name.lower().replace("_", "-")


class UUVTask(Task):
    """uuv_env scenarios as BenchMARL tasks (``UUVTask.KEEP_V1.get_task(config)``)."""

    KEEP_V1 = None
    REFORM_V1 = None
    OBSTACLE_V1 = None
    KEEP_V0 = None
    REFORM_V0 = None
    OBSTACLE_V0 = None

    @staticmethod
    def associated_class() -> type[UUVTaskClass]:
        return UUVTaskClass

    def get_task(self, config: dict[str, Any] | None = None,
                 core_factory: CoreFactory | None = None) -> UUVTaskClass:
        """The task with ``config`` (EnvConfig fields, optional ``scenario``); no YAML file.
        ``core_factory``: the core of the batched environments (module docstring)."""
        return UUVTaskClass(self.name, config, core_factory)

    def get_from_yaml(self, path: str | None = None) -> UUVTaskClass:
        """The task on the scenario's defaults (there are no task YAML files)."""
        if path is not None:
            raise ValueError(f"path={path!r}: uuv_env tasks have no YAML config; pass a dict to get_task")
        return self.get_task()


class FormationErrorLog(Callback):
    """Per collected batch: the episode-mean formation error (m) of the episodes that ended in
    it (``history``, NaN if none ended) and the mean formation error over all its steps
    (``step_history``)."""

    def __init__(self, verbose: bool = True) -> None:
        super().__init__()
        self.history: list[float] = []
        self.step_history: list[float] = []
        self.verbose = verbose
        self._start = time.perf_counter()

    def on_batch_collected(self, batch: TensorDictBase) -> None:
        step_mean = _batch_mean(batch, "formation_error")
        if step_mean is None:
            raise KeyError("the collected batch has no ('next', group, 'info', 'formation_error')")
        ended = episode_end_mean(batch)
        self.history.append(float("nan") if ended is None else ended)
        self.step_history.append(step_mean)
        if self.verbose:
            print(f"iteration {len(self.history)}: episode-mean formation error {self.history[-1]:.3f} m "
                  f"(episodes ended in the batch), batch mean {step_mean:.3f} m "
                  f"({time.perf_counter() - self._start:.0f} s)", flush=True)


def make_experiment(scenario: str = "keep-v1", algorithm: str = "mappo", *, seed: int = 0,
                    iterations: int = 3, frames_per_batch: int = 6000, envs_per_worker: int = 10,
                    lr: float = 3e-4, minibatch_size: int = 400, epochs: int = 10,
                    std_init: float | None = None, num_cells: Sequence[int] | None = None,
                    normalize_advantage: bool = False, task_options: dict[str, bool] | None = None,
                    save_folder: str | None = None, callbacks: Sequence[Callback] = (),
                    core_factory: CoreFactory | None = None, **overrides: Any) -> Experiment:
    """A BenchMARL experiment of ``algorithm`` on ``scenario`` with BenchMARL's default
    algorithm and MLP configs, no loggers, no evaluation and no checkpoints.

    ``frames_per_batch`` env steps (each of all N vehicles) are collected per iteration from
    ``envs_per_worker`` environments and trained on for ``epochs`` passes in minibatches of
    ``minibatch_size`` env steps. ``std_init`` (on-policy algorithms): the policy's initial
    action standard deviation (before the tanh squashing), BenchMARL's ``scale_mapping``
    ``biased_softplus_<std_init>``; None keeps BenchMARL's default of 1. ``num_cells``: hidden
    layer sizes of the policy and critic MLPs (None: BenchMARL's [256, 256]).
    ``normalize_advantage`` (MAPPO, IPPO): standardise the advantages of every minibatch (as SB3's
    PPO does; BenchMARL builds its PPO losses without it). ``task_options``: the
    keys of :data:`TASK_OPTIONS`; ``core_factory``: the core of the batched environments
    (:class:`UUVTaskClass`); ``overrides`` are :class:`uuv_env.EnvConfig` fields.
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm={algorithm!r} is unknown; expected one of {sorted(ALGORITHMS)}")
    for name, value in (("iterations", iterations), ("frames_per_batch", frames_per_batch),
                        ("envs_per_worker", envs_per_worker), ("minibatch_size", minibatch_size),
                        ("epochs", epochs)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name}={value!r} is invalid; expected an integer >= 1")
    if std_init is not None and not (isinstance(std_init, (int, float)) and 0.0 < std_init <= 10.0):
        raise ValueError(f"std_init={std_init!r} is invalid; expected a number in (0, 10] or None")
    unknown = sorted(set(task_options or {}) - set(TASK_OPTIONS))
    if unknown:
        raise ValueError(f"task_options {unknown} are unknown; expected keys of {sorted(TASK_OPTIONS)}")
    task = UUVTask.KEEP_V1.get_task({"scenario": scenario, **(task_options or {}), **overrides},
                                    core_factory=core_factory)
    cfg = ExperimentConfig.get_from_yaml()
    cfg.loggers, cfg.evaluation, cfg.render, cfg.create_json = [], False, False, False
    cfg.checkpoint_interval, cfg.checkpoint_at_end = 0, False
    cfg.max_n_iters, cfg.max_n_frames, cfg.lr = iterations, None, lr
    cfg.on_policy_collected_frames_per_batch = cfg.off_policy_collected_frames_per_batch = frames_per_batch
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = envs_per_worker
    cfg.on_policy_minibatch_size = min(minibatch_size, frames_per_batch)
    cfg.on_policy_n_minibatch_iters = epochs
    cfg.off_policy_n_optimizer_steps = min(cfg.off_policy_n_optimizer_steps, 100)
    cfg.save_folder = save_folder
    algo_cfg = ALGORITHMS[algorithm]()
    if std_init is not None:
        if not hasattr(algo_cfg, "scale_mapping"):
            raise ValueError(f"std_init applies to mappo and ippo, not {algorithm}")
        algo_cfg.scale_mapping = f"biased_softplus_{float(std_init)}"
    models = [MlpConfig.get_from_yaml(), MlpConfig.get_from_yaml()]
    if num_cells is not None:
        if not num_cells or any(isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in num_cells):
            raise ValueError(f"num_cells={num_cells!r} is invalid; expected a list of integers >= 1")
        for m in models:
            m.num_cells = list(num_cells)
    exp = Experiment(task=task, algorithm_config=algo_cfg, model_config=models[0],
                     critic_model_config=models[1], seed=seed, config=cfg, callbacks=list(callbacks))
    if normalize_advantage:
        for loss in exp.losses.values():
            if not hasattr(loss, "normalize_advantage"):
                raise ValueError(f"normalize_advantage applies to mappo and ippo, not {algorithm}")
            loss.normalize_advantage = True
    return exp


def main(argv: Sequence[str] | None = None) -> int:
    """Train ``--algorithm`` on ``--scenario`` and print the formation error per iteration."""
    p = argparse.ArgumentParser(prog="python -m uuv_env.integrations.benchmarl", description=main.__doc__)
    p.add_argument("--scenario", default="keep-v1")
    p.add_argument("--algorithm", default="mappo", choices=sorted(ALGORITHMS))
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--frames-per-batch", type=int, default=6000)
    p.add_argument("--envs-per-worker", type=int, default=10)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--minibatch-size", type=int, default=400)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--std-init", type=float, default=None,
                   help="initial action std of MAPPO/IPPO (default: BenchMARL's 1.0)")
    p.add_argument("--normalize-advantage", action="store_true",
                   help="standardise the advantages of every minibatch (MAPPO/IPPO)")
    p.add_argument("--num-cells", type=int, nargs="+", default=None,
                   help="hidden layers of policy and critic (default: BenchMARL's 256 256)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save-folder", default=None, help="BenchMARL output folder (default: cwd)")
    p.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                   help="EnvConfig fields, e.g. action_mode=accel accel_max=0.08")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    log = FormationErrorLog()
    exp = make_experiment(args.scenario, args.algorithm, seed=args.seed, iterations=args.iterations,
                          frames_per_batch=args.frames_per_batch, envs_per_worker=args.envs_per_worker,
                          lr=args.lr, minibatch_size=args.minibatch_size, epochs=args.epochs,
                          std_init=args.std_init, num_cells=args.num_cells,
                          normalize_advantage=args.normalize_advantage, save_folder=args.save_folder,
                          callbacks=[log],
                          **parse_fields(args.set))
    exp.run()
    print("episode-mean formation error per iteration (m):", " ".join(f"{v:.3f}" for v in log.history))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
