"""Command-line entry point ``uuv-env``: ``demo``, ``scenarios``, ``evaluate``, ``train``.

- ``demo`` (the default) rolls out one scenario with the scripted consensus baseline, random
  actions (``--policy random``) or a trained model (``--policy PATH``: a run directory written
  by ``baselines.learning.train``, or its ``model.zip``), prints the formation metrics and writes a PNG
  of the trajectories and the formation error over time.
- ``scenarios`` lists the registered scenarios.
- ``evaluate`` and ``train`` forward their arguments to ``baselines.evaluation.evaluate`` and
  ``baselines.learning.train`` (``uuv-env evaluate --help`` shows theirs); both need the ``rl`` extra.

An expected error (a bad value, an unknown name, a missing file or extra) ends any subcommand
with one line on stderr and exit status 2; ``--debug`` shows its traceback
(``baselines/learning/command_line.py``).

The CLI lives in ``baselines`` because it uses the baselines; ``uuv_env`` never imports
``baselines``.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from uuv_env import list_scenarios, make_env
from uuv_env.env import UUVFormationEnv
from uuv_env.extras import require_rl

from baselines.evaluation.plots import has_reform_event
from baselines.learning.command_line import add_debug_argument, run_command
from baselines.learning.threads import add_threads_argument, threads_from_command_line

__all__ = ["main", "demo", "build_parser", "FORWARDED"]

FORWARDED: dict[str, tuple[str, str]] = {
    "evaluate": ("baselines.evaluation.evaluate",
                 "policies x scenarios x seeds x delays on identical episodes"),
    "train": ("baselines.learning.train", "train one shared SB3 policy on the batched vector env"),
}
"""Subcommands whose arguments go unchanged to ``<module>.main``: name -> (module, help)."""


def is_model_path(policy: str) -> bool:
    """Whether ``policy`` is meant as a trained model's path: anything not a registered name."""
    from baselines.scripted.registry import POLICIES

    return policy not in POLICIES


def demo_env_and_policy(policy: str, scenario: str | None,
                        overrides: dict[str, Any]) -> tuple[UUVFormationEnv, Callable[[Any], Any]]:
    """The demo's env and ``act(obs) -> actions`` for a policy name or a trained model path.

    A trained model brings its own config (scenario, action mode, limits: the env it was trained
    on); ``scenario`` must then be None or the model's scenario.
    """
    if is_model_path(policy):
        from baselines.scripted.registry import POLICIES

        path = Path(policy).resolve()
        if not path.exists():
            raise ValueError(f"--policy {policy!r} is neither a registered policy "
                             f"({', '.join(POLICIES.list())}) nor an existing model path (a "
                             "baselines.learning.train run directory or its model.zip)")
        require_rl("uuv-env demo --policy PATH")
        from baselines.learning.sb3_policy import SB3Policy, load_model

        model, config, stats = load_model(path)
        if scenario is not None and scenario != config.scenario:
            raise ValueError(f"--scenario {scenario!r}: the model at {policy} was trained on "
                             f"{config.scenario!r}; omit --scenario or pass {config.scenario!r}")
        env = UUVFormationEnv(config=config, **overrides)
        from baselines.learning.residual import make_residual_core, residual_of

        residual = residual_of(path)
        if residual is not None:  # PPO residual on consensus: the baseline runs underneath
            env.core = make_residual_core(env.config, 1, residual)
        pol = SB3Policy(model, stats, config.num_vehicles)
        return env, pol.act
    from baselines.scripted.registry import make_policy

    if policy != "random":
        overrides = {"action_mode": "accel", **overrides}
    env = make_env(scenario or "obstacle-v1", **overrides)
    pol = make_policy(policy, env, seed=0)
    pol.reset(0)
    return env, pol.act


def demo(args: argparse.Namespace) -> int:
    """Roll out one episode, print metrics, save a trajectory plot."""
    threads_from_command_line(args.threads)
    overrides: dict[str, Any] = {}
    if args.delay is not None:
        overrides.update(delay="constant", delay_time=args.delay)
    if args.max_cycles is not None:
        overrides["max_cycles"] = args.max_cycles
    env, act = demo_env_and_policy(args.policy, args.scenario, overrides)
    obs, infos = env.reset(seed=args.seed)
    traj = [env.core.state.phys[:2, 0].T.copy()]
    errors = [infos["uuv_0"]["formation_error"]]
    info = infos
    while env.agents:
        obs, rew, term, trunc, info = env.step(act(obs))
        traj.append(env.core.state.phys[:2, 0].T.copy())
        errors.append(info["uuv_0"]["formation_error"])
    m = info["uuv_0"]
    name = Path(args.policy).name if is_model_path(args.policy) else args.policy
    step_s = env.config.decision_steps * env.config.control_period  # one env step = one decision
    print(f"scenario {env.config.scenario}, policy {args.policy}, seed {args.seed}, "
          f"{len(errors) - 1} steps of {step_s:g} s")
    reforms = has_reform_event(env.config.scenario)
    for key in ("formation_error", "formation_error_mean", "formation_error_free", "formed",
                "reform_time", "reform_path_length", "path_length_total", "min_separation_episode",
                "collisions"):
        val = m.get(key)
        if key.startswith("reform_") and not reforms:
            val = "- (no reform event)"  # keep scenarios: the path until the error first settled
        elif key.startswith("reform_") and not m["formed"]:
            val = "- (not formed)"  # the info holds the -1.0 sentinel
        print(f"  {key:24s} {val:.3f}" if isinstance(val, float) else f"  {key:24s} {val}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"demo_{env.config.scenario}_{name}.png"
    plot_demo(np.array(traj), np.array(errors), env, path, args.seed, step_s)
    print(f"wrote {path}")
    return 0


def plot_demo(traj: np.ndarray, errors: np.ndarray, env: UUVFormationEnv, path: Path,
              seed: int, step_s: float | None = None) -> None:
    """Trajectories (left) and formation error from the reset on (right) into ``path``;
    ``step_s``: seconds per env step (default one control period)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from uuv_env.render import plot_trajectories

    fig = Figure(figsize=(11, 4.5), dpi=110)
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2, 1]})
    plot_trajectories(ax1, traj, group=env.core.state.group[0], obstacles=env.core.obstacles,
                      slots_final=env.core.slots_world()[0])
    ax1.set_title(f"{env.config.scenario}: trajectories, seed {seed}")
    t = np.arange(len(errors)) * (step_s or env.config.control_period)
    ax2.plot(t, np.maximum(errors, 1e-6))
    ax2.axhline(env.config.formed_threshold, ls="--", c="grey", lw=0.8, label="formed threshold")
    ax2.set_yscale("log")
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("formation error (m RMS)")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path)


def build_parser() -> argparse.ArgumentParser:
    """The ``uuv-env`` parser; its ``--help`` lists every subcommand."""
    parser = argparse.ArgumentParser(prog="uuv-env", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_debug_argument(parser)
    sub = parser.add_subparsers(dest="command", metavar="{demo,scenarios,evaluate,train}")
    d = sub.add_parser("demo", help="roll out one episode and plot it (the default)")
    d.add_argument("--scenario", default=None, choices=list_scenarios(),
                   help="default obstacle-v1 (a trained model: its own scenario)")
    d.add_argument("--policy", default="consensus",
                   help="consensus | consensus-current | random | PATH of a trained model "
                        "(a baselines.learning.train run directory or its model.zip)")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--delay", type=float, default=None, help="constant delay in s")
    d.add_argument("--max-cycles", type=int, default=None)
    d.add_argument("--out", default="out")
    add_threads_argument(d)
    add_debug_argument(d)
    add_debug_argument(sub.add_parser("scenarios", help="list the registered scenarios"))
    for name, (module, text) in FORWARDED.items():
        sub.add_parser(name, help=f"{text} ({module}); needs the rl extra", add_help=False)
    return parser


def forward(command: str, argv: list[str]) -> int:
    """Run the subcommand's module ``main(argv)`` after checking for the ``rl`` extra."""
    require_rl(f"uuv-env {command}")
    mod = importlib.import_module(FORWARDED[command][0])
    result = mod.main(argv)  # evaluate returns its results, train the run directory
    return result if isinstance(result, int) else 0


def _normalise(argv: list[str]) -> list[str]:
    """``argv`` with the implied ``demo`` subcommand spelled out."""
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help")):
        return ["demo", *argv]
    return argv


def _prog(argv: list[str]) -> str:
    """``uuv-env SUBCOMMAND`` for error messages (``uuv-env`` before a subcommand is known)."""
    argv = _normalise(argv)
    known = ("demo", "scenarios", *FORWARDED)
    return f"uuv-env {argv[0]}" if argv[0] in known else "uuv-env"


def _dispatch(argv: list[str]) -> int:
    argv = _normalise(argv)
    if argv[0] in FORWARDED:
        return forward(argv[0], argv[1:])
    args = build_parser().parse_args(argv)
    if args.command == "scenarios":
        print("\n".join(list_scenarios()))
        return 0
    return demo(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``uuv-env`` console script; returns the exit status (2 after a user
    error, printed as one line; ``--debug`` raises it with its traceback instead)."""
    return run_command(_dispatch, argv, _prog)


if __name__ == "__main__":
    raise SystemExit(main())
