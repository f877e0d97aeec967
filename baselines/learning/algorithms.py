"""The learning algorithms: default hyper-parameters and model construction (SB3 PPO / SAC).

Kept apart from ``baselines.learning.train`` so that loading a saved model (``baselines.learning.model_io``) can
rebuild it without importing the training loop.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ALGOS", "DEFAULTS", "make_model"]

ALGOS = ("ppo", "sac")

#: Default hyper-parameters per algorithm (``--n-steps`` etc. override them). PPO: 128 steps
#: per slot and rollout (8 x 9 slots -> 9216 samples), 4 minibatches, 5 epochs (see the
#: action-mode experiment in the module docstring).
DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": dict(n_steps=128, batch_size=2304, n_epochs=5, learning_rate=3e-4, gamma=0.99,
                gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, net_arch=[64, 64], log_std_init=0.0),
    "sac": dict(buffer_size=100_000, batch_size=256, learning_starts=5_000, learning_rate=3e-4,
                gamma=0.99, tau=0.005, train_freq=1, gradient_steps=4, net_arch=[64, 64],
                log_std_init=-3.0),
}



def make_model(algo: str, venv, seed: int, hp: dict[str, Any], tensorboard: str | None,
               config=None):
    """An SB3 ``algo`` model on ``venv`` with hyper-parameters ``hp`` (``DEFAULTS`` keys).

    ``hp["obs_scale"]`` (True) makes the policy divide observations by
    ``uuv_env.observations.observation_scales`` (``baselines.learning.recipes.ScaledObservation``); that
    needs the :class:`uuv_env.config.EnvConfig` (its observation layout) as ``config``.
    """
    from stable_baselines3 import PPO, SAC

    hp = dict(hp)
    policy_kwargs = dict(net_arch=list(hp.pop("net_arch")), log_std_init=float(hp.pop("log_std_init")))
    if hp.pop("obs_scale", False):
        if config is None:
            raise ValueError("obs_scale=True needs the EnvConfig (its observation layout)")
        from baselines.learning.recipes import scaled_extractor_kwargs

        policy_kwargs.update(scaled_extractor_kwargs(config))
    cls = {"ppo": PPO, "sac": SAC}[algo]
    return cls("MlpPolicy", venv, seed=seed, device="cpu", tensorboard_log=tensorboard,
               policy_kwargs=policy_kwargs, verbose=0, **hp)
