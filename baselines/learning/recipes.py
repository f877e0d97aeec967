"""Training recipes per scenario, and the observation scaling used inside the policy.

``python -m baselines.learning.train --scenario S [--algo A]`` (``uuv-env train --scenario S``) starts
from :func:`recipe_for` ``(S, A)`` when it exists (without ``--algo``: the scenario's first
recipe, PPO): algorithm, EnvConfig overrides (action mode and limit,
decision period, shaping), hyper-parameters (network, ``log_std_init``, rollout sizes),
budget (timesteps and a wall-time limit) and the observation treatment. Every entry states the
measured run it comes from (``baselines/learning/TRAINING_NOTES.md``); scenarios without a recipe keep
the generic defaults of ``baselines.learning.train``.

Why these overrides (``baselines/learning/TRAINING_NOTES.md`` has the measurements):

- ``action_mode="accel"`` with ``accel_max=0.08`` m/s^2: the default hull is directionally
  (yaw-) unstable and has little yaw authority. Through the hand-point feedback linearisation
  an acceleration demand asks for yaw torque in proportion to the lateral component; with a
  large box most of it saturates the torque and the hull departs in yaw, so random or noisy
  actions destabilise it and a learner never sees useful data. At 0.08 m/s^2 every action in
  the box stays inside the actuator limits at cruise speed and keeps the hull stable; the
  scripted PD law still holds the formation with it.
- ``decision_period=0.5`` s: the action is held for 5 control periods (``uuv_env.decision``),
  so one decision visibly moves the slot error and PPO's advantage estimates carry a signal.
- ``shaping="predicted_error"``: the potential-based term on ``|e + 2 s de/dt|`` (true state,
  training-time only); it does not change the optimal policy.
- ``log_std_init=-1.5``: SB3's default exploration noise (std 1 on a +-1 box) turns even the
  consensus controller's actions into noise that wrecks the formation.

Residual recipes (``Recipe.residual``, ``baselines/learning/residual.py``: "PPO residual on consensus"):
the learned action is a correction of at most ``scale`` m/s^2 added to the scripted baseline's
hand-point acceleration, which is recomputed from the observation every control period; the
env's ``accel_max`` is 1 m/s^2 so that the baseline keeps its full authority (with a zero
residual the agent *is* the baseline), and the policy's mean starts at zero. obstacle-v1's
default recipe is one; ``--variant plain`` gives the plain PPO recipe measured before it.
Named variants (``--variant NAME``, :data:`VARIANTS`): keep-v1 ``long-delay`` trains the
residual at a constant 0.7446 s delay (0.75 s effective: 1.5 x the v0 consensus margin of 0.496 s;
keep-v1's own consensus margin is 0.342 s); keep-v2 ``plain`` trains PPO without a scripted base
over the v2 delays, the row reported beside the residual.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["Recipe", "RECIPES", "LEARNABLE_INTERFACE", "VARIANTS", "LONG_DELAY", "Settings", "recipe_for",
           "add_recipe_arguments", "resolve_settings", "scaled_extractor_kwargs"]

#: Env overrides that make every action of the box safe, and the 0.5 s decision with shaping.
LEARNABLE_INTERFACE: dict[str, Any] = dict(action_mode="accel", accel_max=0.08, decision_period=0.5,
                                           shaping="predicted_error", shaping_horizon=2.0)

#: PPO at a 0.5 s decision: 128 decisions per slot and rollout (8 x 9 slots -> 9216 samples).
_PPO: dict[str, Any] = dict(n_steps=128, batch_size=2304, n_epochs=5, learning_rate=3e-4,
                            gamma=0.99, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0,
                            net_arch=[64, 64], log_std_init=-1.5)


@dataclass(frozen=True)
class Recipe:
    """A measured training recipe.

    Attributes:
        algo: ``"ppo"`` or ``"sac"``.
        overrides: EnvConfig fields for training (and for evaluating the trained model).
        hyperparams: SB3 hyper-parameters (``baselines.learning.train.DEFAULTS`` keys).
        timesteps: SB3 timesteps (decisions x slots).
        time_limit: wall-time limit in seconds (None: none).
        num_envs: environments (x N vehicles = SB3 slots).
        normalize: wrap in ``VecNormalize`` (False: the policy divides by
            ``uuv_env.observations.observation_scales`` itself,
            ``baselines.learning.sb3_scaling.ScaledObservation``).
        measured: where the recipe comes from (the run recorded in the training notes).
        residual: ``baselines.learning.residual.ResidualSpec.to_dict()`` of a residual recipe (the
            learned action is added to that scripted baseline's), or None.
    """

    algo: str
    overrides: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    timesteps: int = 1_000_000
    time_limit: float | None = None
    num_envs: int = 8
    normalize: bool = False
    measured: str = ""
    residual: dict[str, Any] | None = None


#: SAC at a 0.5 s decision: a 1 M-transition buffer (100 k holds under two rollouts of 8 x 9
#: slots of a keep episode), SAC's small initial noise.
_SAC: dict[str, Any] = dict(buffer_size=1_000_000, batch_size=256, learning_starts=5_000,
                            learning_rate=3e-4, gamma=0.99, tau=0.005, train_freq=1,
                            gradient_steps=4, net_arch=[64, 64], log_std_init=-3.0)


def _recipes(measured_ppo: str, measured_sac: str, ppo_timesteps: int = 5_000_000) -> dict[str, Recipe]:
    return {"ppo": Recipe(algo="ppo", overrides=dict(LEARNABLE_INTERFACE), hyperparams=dict(_PPO),
                          timesteps=ppo_timesteps, time_limit=1800.0, measured=measured_ppo),
            "sac": Recipe(algo="sac", overrides=dict(LEARNABLE_INTERFACE), hyperparams=dict(_SAC),
                          timesteps=5_000_000, time_limit=1800.0, measured=measured_sac)}


#: The residual: at most 0.08 m/s^2 (the plain recipes' safe box) on top of the baseline, whose
#: own authority needs ``accel_max`` 1 m/s^2 (its envelope is 0.3 m/s^2 plus feed-forward).
_RESIDUAL: dict[str, Any] = dict(base="consensus", scale=0.08)
_RESIDUAL_ENV: dict[str, Any] = dict(LEARNABLE_INTERFACE, accel_max=1.0)

#: The long-delay setting: a constant 0.7446 s delay (0.75 s effective), 1.5 x the v0 consensus
#: margin of 0.496 s (keep-v1's own consensus margin is 0.342 s).
LONG_DELAY: dict[str, Any] = dict(delay="constant", delay_time=0.7446)


def _residual(measured: str, timesteps: int, time_limit: float, **env: Any) -> Recipe:
    return Recipe(algo="ppo", overrides={**_RESIDUAL_ENV, **env}, hyperparams=dict(_PPO),
                  timesteps=timesteps, time_limit=time_limit, measured=measured,
                  residual=dict(_RESIDUAL))


#: v2: one policy per scenario over every delay, a residual on the predictor baseline trained with
#: a constant delay drawn per episode from 0-4 s (``EnvConfig.delay_range``).
V2_DELAYS: dict[str, Any] = dict(delay="constant", delay_range=(0.0, 4.0))


def _residual_v2(measured: str, timesteps: int, time_limit: float) -> Recipe:
    base = _residual(measured, timesteps, time_limit, **V2_DELAYS)
    return Recipe(**{**base.__dict__, "residual": dict(_RESIDUAL, base="predictor")})


_OBSTACLE_PLAIN = _recipes("TRAINING_NOTES.md, obstacle-v1 PPO (720 s: did not form)",
                           "not measured: the keep-v1 SAC recipe", ppo_timesteps=10_000_000)

#: scenario -> algorithm -> recipe; the first algorithm is the scenario's default.
RECIPES: dict[str, dict[str, Recipe]] = {
    "keep-v1": _recipes("TRAINING_NOTES.md, keep-v1 PPO", "TRAINING_NOTES.md, keep-v1 SAC"),
    # reform-v1 formed only after ~6 M timesteps (5 M run + 5 M resumed): budget 10 M
    "reform-v1": _recipes("TRAINING_NOTES.md, reform-v1 PPO", "not measured: the keep-v1 SAC recipe",
                          ppo_timesteps=10_000_000),
    "obstacle-v1": {"ppo": _residual("TRAINING_NOTES.md, obstacle-v1 PPO residual on consensus",
                                     3_000_000, 1200.0),
                    "sac": _OBSTACLE_PLAIN["sac"]},
    "keep-v2": {"ppo": _residual_v2("TRAINING_NOTES.md, keep-v2 PPO residual on predictor", 4_000_000,
                                    2700.0)},
    "reform-v2": {"ppo": _residual_v2("not measured: the keep-v2 recipe", 4_000_000, 2700.0)},
    "obstacle-v2": {"ppo": _residual_v2("not measured: the keep-v2 recipe", 4_000_000, 2700.0)},
}

#: scenario -> variant name -> recipe (``--variant NAME``).
VARIANTS: dict[str, dict[str, Recipe]] = {
    "keep-v1": {"long-delay": _residual("TRAINING_NOTES.md, keep-v1 long delay, PPO residual on "
                                        "consensus", 5_000_000, 1800.0, **LONG_DELAY)},
    "obstacle-v1": {"plain": _OBSTACLE_PLAIN["ppo"]},
    # the learned policy alone over the same delays: the row beside the residual
    "keep-v2": {"plain": Recipe(algo="ppo", overrides={**LEARNABLE_INTERFACE, **V2_DELAYS},
                                hyperparams=dict(_PPO), timesteps=5_000_000, time_limit=1800.0,
                                measured="TRAINING_NOTES.md, keep-v2 plain PPO")},
}


def recipe_for(scenario: str, algo: str | None = None, variant: str | None = None) -> Recipe | None:
    """The recipe of ``scenario`` for ``algo`` (None: the scenario's default algorithm), or
    None when there is none (generic ``baselines.learning.train`` defaults). ``variant``: the named
    variant of :data:`VARIANTS` instead (its algorithm must agree with ``algo``).

    Raises:
        ValueError: an unknown variant, or one whose algorithm is not ``algo``.
    """
    if variant is not None:
        names = sorted(VARIANTS.get(scenario, {}))
        if variant not in names:
            raise ValueError(f"variant={variant!r}: {scenario} has the variants {names}")
        rec = VARIANTS[scenario][variant]
        if algo is not None and algo != rec.algo:
            raise ValueError(f"variant={variant!r} of {scenario} is a {rec.algo} recipe, not {algo}")
        return rec
    table = RECIPES.get(scenario)
    if not table:
        return None
    return table[next(iter(table))] if algo is None else table.get(algo)


@dataclass
class Settings:
    """What ``baselines.learning.train`` runs after the recipe and the command line are merged."""

    recipe: Recipe | None
    algo: str
    overrides: dict[str, Any]
    hyperparams: dict[str, Any]
    observations: str
    timesteps: int
    num_envs: int
    time_limit: float | None
    residual: Any = None  # baselines.learning.residual.ResidualSpec or None


def add_recipe_arguments(p) -> None:
    """The command-line options of ``baselines.learning.train`` that concern recipes and curves."""
    p.add_argument("--no-recipe", action="store_true",
                   help="ignore the scenario's measured recipe (baselines.learning.recipes.RECIPES) and use "
                        "the generic defaults (ppo, 1 M timesteps, 8 envs, VecNormalize)")
    p.add_argument("--observations", choices=("vecnormalize", "scales", "raw"), default=None,
                   help="vecnormalize: VecNormalize statistics; scales: the policy divides by "
                        "uuv_env.observations.observation_scales (no statistics); raw: neither. "
                        "Default: the recipe's, else vecnormalize (raw with --no-normalize)")
    p.add_argument("--variant", default=None, metavar="NAME",
                   help="a named recipe variant of the scenario (baselines.learning.recipes.VARIANTS): "
                        "keep-v1 long-delay (PPO residual on consensus at a constant 0.7446 s "
                        "delay), obstacle-v1 plain (PPO without the residual), keep-v2 plain")
    p.add_argument("--residual", default=None, metavar="BASE",
                   help="learn a residual on the scripted baseline BASE (e.g. consensus; "
                        "baselines/learning/residual.py), or 'none'. Default: the recipe's")
    p.add_argument("--residual-scale", type=float, default=None, metavar="M_S2",
                   help="acceleration (m/s^2) of a residual action of magnitude 1 (default: the "
                        "recipe's, else 0.08)")
    p.add_argument("--no-curves", action="store_true",
                   help="skip learning_curve.csv/.png and the final deterministic evaluation")


def resolve_settings(args, set_overrides: dict[str, Any]) -> Settings:
    """Merge the recipe of ``args.scenario`` / ``args.algo`` (none with ``--no-recipe`` or
    ``--resume``) with the explicit options: flags and ``--set`` win over the recipe."""
    from baselines.learning.residual import ResidualSpec

    variant = getattr(args, "variant", None)
    if variant is not None and (args.no_recipe or args.resume):
        raise SystemExit(f"--variant {variant} contradicts --no-recipe / --resume")
    try:
        recipe = None if (args.no_recipe or args.resume) else recipe_for(args.scenario, args.algo, variant)
    except ValueError as e:
        raise SystemExit(f"--variant: {e}") from None
    algo = args.algo or (recipe.algo if recipe else "ppo")
    overrides = dict(recipe.overrides) if recipe else {}
    if args.action_mode or not recipe:
        overrides["action_mode"] = args.action_mode or "accel"
    overrides.update(set_overrides)
    if args.observations:
        observations = args.observations
    elif recipe:
        observations = "vecnormalize" if recipe.normalize else "scales"
    else:
        observations = "raw" if args.no_normalize else "vecnormalize"
    if args.no_normalize and observations == "vecnormalize":
        raise SystemExit("--no-normalize contradicts --observations vecnormalize")
    hp: dict[str, Any] = dict(recipe.hyperparams) if recipe else {}
    if observations == "scales":
        hp["obs_scale"] = True
    res = dict(recipe.residual) if recipe and recipe.residual else None
    base = getattr(args, "residual", None)
    if base is not None:
        res = None if base == "none" else {**(res or {"scale": 0.08}), "base": base}
    scale = getattr(args, "residual_scale", None)
    if scale is not None:
        if res is None:
            raise SystemExit("--residual-scale needs a residual (--residual BASE or a residual recipe)")
        res["scale"] = scale
    if res is not None and args.resume:
        raise SystemExit("--residual: a resumed run keeps its own residual (config.json)")
    try:
        residual = ResidualSpec.from_dict(res)
    except ValueError as e:
        raise SystemExit(f"--residual: {e}") from None
    return Settings(
        recipe=recipe, algo=algo, overrides=overrides, hyperparams=hp, observations=observations,
        timesteps=args.timesteps or (recipe.timesteps if recipe else 1_000_000),
        num_envs=args.num_envs or (recipe.num_envs if recipe else 8),
        time_limit=args.time_limit if args.time_limit is not None
        else (recipe.time_limit if recipe else None), residual=residual)


def scaled_extractor_kwargs(config) -> dict[str, Any]:
    """``policy_kwargs`` entries that make an SB3 policy divide observations by
    ``observation_scales`` of ``config``'s layout (JSON-safe: the scales are a list)."""
    from uuv_env.observations import ObservationLayout, observation_scales

    from baselines.learning.sb3_scaling import ScaledObservation

    scales = observation_scales(ObservationLayout.for_config(config))
    return dict(features_extractor_class=ScaledObservation,
                features_extractor_kwargs=dict(scales=[float(s) for s in scales]))
