"""Render the README's picture: one episode of a scenario flown by a scripted policy.

    python docs/figures/make_readme_figure.py                       # keep-v1, consensus, seed 0
    python docs/figures/make_readme_figure.py --scenario obstacle-v1 --policy pinning

The episode runs in the PettingZoo env (``uuv_env.make_env``) with the policy of
``baselines.make_policy``; the frame is drawn by the environment's own renderer
(``uuv_env.render.Renderer``, what ``render_mode="rgb_array"`` returns) at the episode's end, with
every vehicle's whole path as its trail, and saved as a PNG (default
``docs/figures/readme_formation.png``, the file README.md shows).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.image import imsave

from baselines import make_policy
from uuv_env import list_scenarios, make_env
from uuv_env.render import Renderer

HERE = Path(__file__).resolve().parent


def render_episode(scenario: str, policy: str, seed: int, width: int, height: int,
                   max_cycles: int | None = None) -> np.ndarray:
    """The (H, W, 3) uint8 frame at the end of one episode, trails from the reset on."""
    overrides = {} if policy == "random" else {"action_mode": "accel"}  # as uuv-env demo
    if max_cycles is not None:
        overrides["max_cycles"] = max_cycles
    env = make_env(scenario, **overrides)
    pol = make_policy(policy, env, seed=seed)
    pol.reset(seed)
    obs, _ = env.reset(seed=seed)
    trail = [env.core.positions()[0]]
    while env.agents:
        obs, _, _, _, _ = env.step(pol.act(obs))
        trail.append(env.core.positions()[0])
    view = env.core.render_view(0, trails=np.array(trail))
    cfg = env.config
    view.title = (f"{scenario}: {cfg.num_vehicles} vehicles, scripted {policy} policy, delay "
                  f"{cfg.delay} up to {cfg.delay_time:g} s, seed {seed}")
    renderer = Renderer(width, height)
    try:
        return renderer.rgb(view)
    finally:
        renderer.close()
        env.close()


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="keep-v1", choices=list_scenarios())
    ap.add_argument("--policy", default="consensus", help="a scripted policy of make_policy")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="1000x460", help="WIDTHxHEIGHT in pixels")
    ap.add_argument("--max-cycles", type=int, default=None, help="default: the scenario's episode")
    ap.add_argument("--out", type=Path, default=HERE / "readme_formation.png")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    frame = render_episode(args.scenario, args.policy, args.seed, width, height, args.max_cycles)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    imsave(args.out, frame, metadata={"Software": None})
    print(f"wrote {args.out} ({width} x {height})")
    return args.out


if __name__ == "__main__":
    main()
