"""Probe: does PPO learn to close in on a motionless ant in Sumo Ants from a dense reward?

The learner trains against a fixed opponent (default ``zero``) in a world without randomization
(``--randomization``, default 0: the ring and the starts at the middle of their ranges), with the
preset's PPO settings, on the paper's exploration reward (``--alpha``, default 1: the
dense reward alone; below 1 mixed with the sparse win/loss reward) plus, optionally,
a static term ``-w * gap`` (the distance between the two centres of mass, as Run to Goal's
``-|x - g|``) and the game's optional speed terms (``--game-kwargs``). Every ``--every``
timesteps it prints, over the last 40 finished episodes: the mean closest gap, how many touched
the other ant, how many pushed it out of the ring or made it fall ("opponent out"),
how many ended with the learner fallen or out of the ring, after a contact or not ("lost"),
and the mean of the lowest height the other ant's torso reached ("opp lowest z"; it falls at 0.8 m).

``--push-out-weight w`` adds ``w * r``, ``r`` the other ant's torso distance from the ring's
centre: a static term, paid at every step for where the other ant stands, as ``-w * gap`` is for
being close (the game's ``push_reward_weight`` pays the speed of that distance, only while it
grows). ``--seat`` fixes the learner's seat (default ``random``, drawn every episode).

``--drive-weight w`` adds ``-w * |xy - g|``, ``xy`` the learner's centre of mass and ``g`` the
point where the ray from the learner's torso through the other's leaves the ring, fixed at
reset: Run to Goal's static ``-|x - g|`` with the goal beyond the other ant, so that running to
it shoves the other ant ahead (in Run to Goal the runners shoved a motionless ant up to 3.6 m).
Its weight must pass 1 for the goal to outweigh the paper's ``-||xy||`` beyond the centre.

``--lift-weight w`` adds ``w * max(0, z - 0.9)`` while the two touch, ``z`` the other ant's
torso height (a motionless ant's rests at 0.872 m): the released Sumo ants push a motionless
ant out by getting their legs under it, its torso 0.97-1.39 m high while they touch, and
shove it once its feet have lost their grip. The line's "opp highest z" is the mean of the
episodes' highest such height while touching.

``--opponent-mass s`` scales the other ant's body masses and inertias by ``s`` (a lighter ant
presses less on its feet, so it slides at a smaller push): does pushing a motionless ant out
come within reach once the push it needs is smaller? With ``--opponent-mass-final f`` the scale
goes linearly from ``s`` to ``f`` over ``--mass-timesteps`` (set at each rollout's start) and
stays at ``f``: does what was learned against a light ant carry over to a heavier one? The
line then starts with the scale of the moment.

``--randomization-final f`` raises the randomization level linearly from ``--randomization`` to
``f`` over ``--randomization-timesteps`` (the library's ``RandomizationCurriculum``, as in
training): does a push learned in the middle of every range survive as the ring's size and the
starts spread? ``--randomization-delay d`` holds the level at ``--randomization`` for the first
``d`` timesteps before it rises (the curriculum's ``delay_timesteps``). ``--target-kl k``
stops each update's epochs once the KL to the rollout's policy passes ``1.5 k`` (SB3's
``target_kl``; default none, as the Sumo preset).

``--topple-weight w`` adds ``w * (h_before - h_after) / dt``, the speed at which the other
ant's torso sinks, with its height ``h`` clipped to [0.8, 0.95] m: between the fall line and a
little above where a motionless ant's torso rests (0.872 m), so the drop at the start pays
next to nothing and a win by a fall pays in full. Potential-based, as the game's speed terms.

``--algo sac`` trains SB3's SAC instead (rl-zoo3's MuJoCo settings: 2 x 256, batch 256, one
gradient step per collection step of ``--n-envs`` envs, 10k random steps first), normalized as
PPO is: is an off-policy learner's sample efficiency worth its cost per sample here?
``--width`` sets PPO's hidden units (the preset: the paper's 128).

    python benchmarks/sumo_probe.py --gap-weight 1 --timesteps 1200000
    python benchmarks/sumo_probe.py --game-kwargs '{"approach_reward_weight": 1}'
    python benchmarks/sumo_probe.py --alpha 0.5 --gap-weight 1 --topple-weight 20 \
        --game-kwargs '{"push_reward_weight": 3}'
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np
import torch
from _probe import EpisodeProgress, preset_ppo, sac_learner
from sb3_selfplay.envs.bodies import AgentIndex
from stable_baselines3.common.callbacks import CallbackList

from sb3_selfplay.callbacks import OpponentHandicap, RandomizationCurriculum
from sb3_selfplay.cli import json_object
from sb3_selfplay.trainer import TrainerError, _resolve_hyperparams
from sb3_selfplay.view import SelfPlayEnv

#: top of the torso heights the topple term pays over, a little above where a motionless
#: ant's torso rests; the bottom is the body's Sumo fall line (``sumo_fallen_z``)
TOPPLE_TOP = 0.95
#: the height above which the lift term pays for the other ant's torso, a little above where
#: a motionless ant's rests (0.872 m)
LIFT_FLOOR = 0.9


class ProbeTerms(gymnasium.Wrapper):
    """Adds ``-gap_weight * gap``, the topple term and ``push_out_weight`` times the other ant's
    distance from the centre to the reward; records the episode's
    closest gap and the other ant's lowest torso height."""

    def __init__(
        self,
        env: SelfPlayEnv,
        gap_weight: float,
        topple_weight: float = 0.0,
        push_out_weight: float = 0.0,
        drive_weight: float = 0.0,
        lift_weight: float = 0.0,
    ) -> None:
        super().__init__(env)
        self.drive_weight = drive_weight
        self.lift_weight = lift_weight
        self.highest = 0.0
        self.goal = np.zeros(2)
        self.gap_weight = gap_weight
        self.topple_weight = topple_weight
        self.push_out_weight = push_out_weight
        self.closest = np.inf
        self.height = self.lowest = np.inf

    def _other_agent(self) -> AgentIndex:
        view = self.env.unwrapped
        return view.game.agents[1 - view.seat]

    def _other_torso_z(self) -> float:
        return float(self._other_agent().torso_z(self.env.unwrapped.game.data))

    def _topple_height(self, z: float) -> float:
        return min(max(z, self.env.unwrapped.game.body.sumo_fallen_z), TOPPLE_TOP)

    def _gap(self) -> float:
        game = self.env.unwrapped.game
        a, b = (agent.com(game.data)[:2] for agent in game.agents)
        return float(np.linalg.norm(a - b))

    def _drive_goal(self) -> np.ndarray:
        """Where the ray from the learner's torso through the other's leaves the ring."""
        view = self.env.unwrapped
        game = view.game
        me = game.agents[view.seat].torso_xy(game.data)
        direction = self._other_agent().torso_xy(game.data) - me
        direction = direction / max(float(np.linalg.norm(direction)), 1e-9)
        along = float(me @ direction)
        t = -along + np.sqrt(along**2 - float(me @ me) + game.radius**2)
        return me + t * direction

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        if self.drive_weight:
            self.goal = self._drive_goal()
        self.highest = 0.0
        self.closest = self._gap()
        self.lowest = z = self._other_torso_z()
        self.height = self._topple_height(z)
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        gap = self._gap()
        self.closest = min(self.closest, gap)
        info["closest_gap"] = self.closest
        info["touched"] = bool(self.env.unwrapped.game.contact_happened)
        z = self._other_torso_z()
        self.lowest = min(self.lowest, z)
        info["opponent_lowest_z"] = self.lowest
        if self.env.unwrapped.game.touching(0, 1):
            self.highest = max(self.highest, z)
            reward += self.lift_weight * max(0.0, z - LIFT_FLOOR)
        info["opponent_highest_z"] = self.highest
        view = self.env.unwrapped
        info["learner_fell_or_out"] = bool(terminated and view.game.lost(view.seat))
        height = self._topple_height(z)
        topple = self.topple_weight * (self.height - height) / self.env.unwrapped.game.dt
        self.height = height
        out = self.push_out_weight * self._other_agent().torso_radius(self.env.unwrapped.game.data)
        reward = reward - self.gap_weight * gap + topple + out
        if self.drive_weight:
            view = self.env.unwrapped
            my_xy = view.game.agents[view.seat].com(view.game.data)[:2]
            reward -= self.drive_weight * float(np.linalg.norm(my_xy - self.goal))
        return observation, reward, terminated, truncated, info


class Progress(EpisodeProgress):
    """Prints the closest gap, the contacts, the wins and the other ant's lowest torso height,
    over recent episodes; first the opponent's mass scale and the randomization level of the
    moment, given a handicap or a curriculum."""

    def __init__(
        self,
        every: int,
        handicap: OpponentHandicap | None = None,
        curriculum: RandomizationCurriculum | None = None,
    ) -> None:
        super().__init__(every)
        self.handicap = handicap
        self.curriculum = curriculum

    def record(self, info: dict) -> tuple[float, bool, bool, float, float, bool]:
        out, lost = info.get("outcome") == "win", info["learner_fell_or_out"]
        lowest, highest = info["opponent_lowest_z"], info["opponent_highest_z"]
        return info["closest_gap"], info["touched"], out, lowest, highest, lost

    def describe(self, recent: list[tuple[float, bool, bool, float, float, bool]]) -> str:
        return (
            f"{'' if self.handicap is None else f'mass x{self.handicap.value:.2f} '}"
            f"{'' if self.curriculum is None else f'rand {self.curriculum.value:.2f} '}"
            f"closest gap {np.mean([e[0] for e in recent]):4.2f} m"
            f"  touched {sum(e[1] for e in recent)}/{len(recent)}"
            f"  opponent out {sum(e[2] for e in recent)}/{len(recent)}"
            f"  lost {sum(e[5] for e in recent)}/{len(recent)}"
            f"  opp lowest z {np.mean([e[3] for e in recent]):5.3f} m"
            f"  opp highest z {np.mean([e[4] for e in recent if e[1]] or [0.0]):5.3f} m"
        )


def main() -> None:
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gap-weight", type=float, default=0.0)
    parser.add_argument(
        "--topple-weight", type=float, default=0.0, help="weight of the torso-sinking term"
    )
    parser.add_argument(
        "--push-out-weight", type=float, default=0.0, help="weight of the other ant's radius"
    )
    parser.add_argument(
        "--seat", default="random", choices=("0", "1", "random"), help="the learner's seat"
    )
    parser.add_argument(
        "--drive-weight", type=float, default=0.0, help="weight of the goal beyond the other ant"
    )
    parser.add_argument(
        "--lift-weight", type=float, default=0.0, help="weight of the other ant's torso lifted"
    )
    parser.add_argument(
        "--opponent-mass", type=float, default=1.0, help="scale of the other ant's masses"
    )
    parser.add_argument(
        "--opponent-mass-final", type=float, default=None, help="the mass scale at the end"
    )
    parser.add_argument("--mass-timesteps", type=int, default=1_500_000)
    parser.add_argument(
        "--game-kwargs", type=json_object, default={}, help="JSON game keyword arguments"
    )
    parser.add_argument("--opponent", default="zero")
    parser.add_argument(
        "--alpha", type=float, default=1.0, help="exploration weight (1: dense reward only)"
    )
    parser.add_argument(
        "--randomization", type=float, default=0.0, help="the game's randomization level"
    )
    parser.add_argument(
        "--randomization-final",
        type=float,
        default=None,
        help="the level at the end of --randomization-timesteps (a curriculum, as in training)",
    )
    parser.add_argument("--randomization-timesteps", type=int, default=3_000_000)
    parser.add_argument(
        "--randomization-delay", type=int, default=0, help="timesteps before the level rises"
    )
    parser.add_argument(
        "--norm-epsilon",
        type=float,
        default=1e-8,
        help="VecNormalize's epsilon: a floor under every feature's variance",
    )
    parser.add_argument(
        "--target-kl",
        type=float,
        default=None,
        help="SB3's target_kl: an update's epochs stop once the KL passes 1.5 x this",
    )
    parser.add_argument(
        "--algo",
        default="ppo",
        choices=("ppo", "sac"),
        help="the learner: the preset's PPO or SB3's SAC (rl-zoo3's MuJoCo settings)",
    )
    parser.add_argument("--width", type=int, default=None, help="PPO's hidden units per layer")
    parser.add_argument(
        "--hyperparams",
        type=json_object,
        default={},
        help="JSON overrides of the preset's PPO keys, as learning.py's, e.g."
        ' \'{"batch_size": 128, "n_epochs": 10}\'',
    )
    parser.add_argument("--n-envs", type=int, default=1, help="SAC's envs in one process")
    parser.add_argument(
        "--gradient-steps", type=int, default=1, help="SAC's gradient steps per collection step"
    )
    parser.add_argument("--timesteps", type=int, default=1_200_000)
    parser.add_argument("--every", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    overrides = args.hyperparams
    try:  # the trainer's own resolution: the preset, the overrides, its checks of each value
        values = _resolve_hyperparams(
            "SumoAnts-v0",
            "ppo",
            {"target_kl": args.target_kl, "width": args.width, **overrides},
        )
    except TrainerError as error:
        parser.error(f"--hyperparams: {error}")
    game_kwargs = args.game_kwargs

    def make() -> gymnasium.Env:
        env = SelfPlayEnv(
            "sumo-ants",
            opponent=args.opponent,
            seat=args.seat if args.seat == "random" else int(args.seat),
            alpha=args.alpha,
            randomization=args.randomization,
            **game_kwargs,
        )
        return ProbeTerms(
            env,
            args.gap_weight,
            topple_weight=args.topple_weight,
            push_out_weight=args.push_out_weight,
            drive_weight=args.drive_weight,
            lift_weight=args.lift_weight,
        )

    final = args.opponent_mass if args.opponent_mass_final is None else args.opponent_mass_final
    if args.algo == "sac":
        model = sac_learner(
            make,
            n_envs=args.n_envs,
            seed=args.seed,
            epsilon=args.norm_epsilon,
            gradient_steps=args.gradient_steps,
        )
    else:
        model = preset_ppo(make, values, seed=args.seed, epsilon=args.norm_epsilon)
    # the library's handicap: each view lightens whichever seat its opponent takes, from the
    # next reset on (SelfPlayEnv.set_opponent_mass_scale, pushed at each rollout's start)
    scaled = (args.opponent_mass, final) != (1.0, 1.0)
    mass = OpponentHandicap(args.mass_timesteps, args.opponent_mass, final) if scaled else None
    level_final = args.randomization_final
    curriculum = (
        None
        if level_final is None
        else RandomizationCurriculum(
            args.randomization_timesteps,
            args.randomization,
            level_final,
            delay_timesteps=args.randomization_delay,
        )
    )
    progress = Progress(args.every, mass, curriculum)
    print(
        f"gap weight {args.gap_weight}, topple weight {args.topple_weight},"
        f" push-out weight {args.push_out_weight}, drive weight {args.drive_weight},"
        f" lift weight {args.lift_weight}, opponent mass x{args.opponent_mass} -> x{final}"
        f" over {args.mass_timesteps},"
        f" seat {args.seat},"
        f" game kwargs {game_kwargs}, alpha {args.alpha},"
        f" randomization {args.randomization}"
        f"{'' if curriculum is None else f' -> {level_final} over {args.randomization_timesteps}'}"
        f"{'' if curriculum is None else f' after {args.randomization_delay}'}"
        f", vs {args.opponent}, normalization epsilon {args.norm_epsilon:g}"
        f", target_kl {values['target_kl']}"
        + (
            f", SAC on {args.n_envs} envs, {args.gradient_steps} gradient steps a step"
            if args.algo == "sac"
            else f", PPO width {values['width']}, overrides {overrides}"
        )
    )
    callbacks = [c for c in (mass, curriculum) if c is not None] + [progress]
    model.learn(args.timesteps, callback=CallbackList(callbacks))


if __name__ == "__main__":
    main()
