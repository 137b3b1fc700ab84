"""Probe: does PPO learn to close in on a motionless ant in Sumo Ants from a dense reward?

The learner trains against a fixed opponent (default ``zero``) in a world without randomization
(``--randomization``, default 0: the ring and the starts at the middle of their ranges), with the
preset's PPO settings, on the paper's exploration reward (``--alpha``, default 1: the
dense reward alone; below 1 mixed with the sparse win/loss reward) plus, optionally,
a static term ``-w * gap`` (the distance between the two centres of mass, as Run to Goal's
``-|x - g|``) and the game's optional speed terms (``--game-kwargs``). Every ``--every``
timesteps it prints, over the last 40 finished episodes: the mean closest gap, how many touched
the other ant, and how many pushed it out of the ring or made it fall ("opp out").

    python benchmarks/sumo_probe.py --gap-weight 1 --timesteps 1200000
    python benchmarks/sumo_probe.py --game-kwargs '{"approach_reward_weight": 1}'
"""

from __future__ import annotations

import argparse
import json

import gymnasium
import numpy as np
import torch
from _probe import EpisodeProgress, preset_ppo

from sb3_selfplay.presets import preset
from sb3_selfplay.view import SelfPlayEnv


class GapTerm(gymnasium.Wrapper):
    """Adds ``-weight * gap`` to the reward and records the episode's closest gap."""

    def __init__(self, env: SelfPlayEnv, weight: float) -> None:
        super().__init__(env)
        self.weight = weight
        self.closest = np.inf

    def _gap(self) -> float:
        game = self.env.unwrapped.game
        a, b = (agent.com(game.data)[:2] for agent in game.agents)
        return float(np.linalg.norm(a - b))

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.closest = self._gap()
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        gap = self._gap()
        self.closest = min(self.closest, gap)
        info["closest_gap"] = self.closest
        info["touched"] = bool(self.env.unwrapped.game.contact_happened)
        return observation, reward - self.weight * gap, terminated, truncated, info


class Progress(EpisodeProgress):
    """Prints the closest gap, the contacts and the ring-outs, over recent episodes."""

    def record(self, info: dict) -> tuple[float, bool, bool]:
        out = "opp out" in info.get("end_reason", "") or info.get("outcome") == "win"
        return info["closest_gap"], info["touched"], out

    def describe(self, recent: list[tuple[float, bool, bool]]) -> str:
        return (
            f"closest gap {np.mean([e[0] for e in recent]):4.2f} m"
            f"  touched {sum(e[1] for e in recent)}/{len(recent)}"
            f"  opponent out {sum(e[2] for e in recent)}/{len(recent)}"
        )


def main() -> None:
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gap-weight", type=float, default=0.0)
    parser.add_argument("--game-kwargs", default="{}", help="JSON game keyword arguments")
    parser.add_argument("--opponent", default="zero")
    parser.add_argument(
        "--alpha", type=float, default=1.0, help="exploration weight (1: dense reward only)"
    )
    parser.add_argument(
        "--randomization", type=float, default=0.0, help="the game's randomization level"
    )
    parser.add_argument("--timesteps", type=int, default=1_200_000)
    parser.add_argument("--every", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    values = preset("SumoAnts-v0")
    game_kwargs = json.loads(args.game_kwargs)

    def make() -> gymnasium.Env:
        env = SelfPlayEnv(
            "sumo-ants",
            opponent=args.opponent,
            seat="random",
            alpha=args.alpha,
            randomization=args.randomization,
            **game_kwargs,
        )
        return GapTerm(env, args.gap_weight)

    model = preset_ppo(make, values, seed=args.seed)
    print(
        f"gap weight {args.gap_weight}, game kwargs {game_kwargs}, alpha {args.alpha},"
        f" randomization {args.randomization}, vs {args.opponent}"
    )
    model.learn(args.timesteps, callback=Progress(args.every))


if __name__ == "__main__":
    main()
