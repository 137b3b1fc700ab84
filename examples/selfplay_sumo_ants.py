"""Self-play on Sumo Ants with PPO, top to bottom.

The learner plays frozen snapshots of its past selves (drawn with ``delta`` at every reset),
seated at random so every snapshot can play either seat; the exploration reward is annealed
from 1 to 0 while the world's randomization rises: the paper's method, with the PPO settings of
the project's preset (``sb3_selfplay/presets.py``). Sumo Ants' preset also has its own recipe (the
ring's half turn, an opponent curriculum, shaping terms; docs/hyperparameters.md), which
``sb3-selfplay train SumoAnts-v0`` uses and this loop leaves out. Before and after training it
measures, on copies kept apart from the training store:

* the exploration (dense) reward per episode against a motionless ant, with a 95% interval:
  what a few minutes of training can move;
* the win rate against a random ant, with a 95% interval: what needs far more training.

It prints both and saves ``<out>/training.png``.

    python examples/selfplay_sumo_ants.py            # about 4 minutes on 2 cores
    python examples/selfplay_sumo_ants.py --quick    # about a minute
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import sb3_selfplay  # noqa: F401  (registers the envs)
from sb3_selfplay.callbacks import SelfPlayCallback
from sb3_selfplay.evaluate import play_match
from sb3_selfplay.opponents import make_opponent
from sb3_selfplay.presets import algo_kwargs, preset
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.view import SelfPlayEnv

try:
    import matplotlib
except ImportError:  # the plot is part of what this example shows
    sys.exit("this example needs matplotlib: pip install -e '.[examples]'")

ENV_ID = "sb3_selfplay/SumoAnts-v0"


def dense_return(snapshot: Path, episodes: int, seed: int) -> tuple[float, float]:
    """Mean exploration reward per episode of a snapshot against a motionless ant, and the
    half-width of its 95% interval."""
    env = SelfPlayEnv("sumo-ants", opponent="zero", seat="random", alpha=1.0)
    player = make_opponent(
        str(snapshot), env.observation_space, env.action_space, deterministic=True
    )
    totals = []
    for episode in range(episodes):
        observation, _ = env.reset(seed=seed + episode)
        player.reset()
        total, done = 0.0, False
        while not done:
            observation, _, terminated, truncated, info = env.step(player.act(observation))
            total += info["reward_dense"]
            done = terminated or truncated
        totals.append(total)
    env.close()
    values = np.asarray(totals)
    return float(values.mean()), float(1.96 * values.std(ddof=1) / np.sqrt(len(values)))


def main() -> None:
    torch.set_num_threads(1)  # small networks: more threads only contend with the envs
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=60_000)
    parser.add_argument("--eval-games", type=int, default=40)
    parser.add_argument("--out", default="runs/sumo_ants")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="short run for a smoke test")
    args = parser.parse_args()
    if args.quick:
        args.timesteps, args.eval_games = 8192, 10
    out = Path(args.out)
    if out.exists():  # a fresh run: snapshots of an earlier run are other players
        shutil.rmtree(out)
    snapshots, evaluation = out / "snapshots", SnapshotStore(out / "eval")
    recipe = preset(ENV_ID, "ppo")

    # 1. Environments: the learner's seat of Sumo Ants, drawn at random every episode;
    #    opponents come from the snapshot store once training starts.
    venv = make_vec_env(
        ENV_ID,
        n_envs=recipe["n_envs"],
        seed=args.seed,
        vec_env_cls=DummyVecEnv,
        env_kwargs={"delta": recipe["delta"], "seat": "random"},
    )
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=recipe["gamma"])

    # 2. The paper's MLP (2 x 128, separate policy and value nets) on PPO, with the preset.
    model = PPO("MlpPolicy", venv, **algo_kwargs(recipe, "ppo"), seed=args.seed)

    # 3. Self-play: a snapshot every rollout; alpha and the randomization curriculum follow the
    #    preset (over 3M steps: a few minutes stay in the dense, exploration phase).
    phase = int(recipe["anneal_timesteps"])
    selfplay = SelfPlayCallback(
        str(snapshots),
        anneal_timesteps=phase,
        curriculum_timesteps=phase,
        delta=recipe["delta"],
    )

    # 4. Measure before training, on a copy kept apart from the training store.
    tags = {"game": "sumo-ants", "role": None}
    before = evaluation.save_model(model, vec_normalize=venv, name="learner", **tags).path
    dense_before = dense_return(before, args.eval_games, seed=10_000)
    wins_before = play_match(
        "sumo-ants", str(before), "random", n_games=args.eval_games, seed=20_000, progress=True
    )

    model.learn(args.timesteps, callback=selfplay, progress_bar=True)

    after = evaluation.save_model(model, vec_normalize=venv, name="learner", **tags).path
    venv.close()
    dense_after = dense_return(after, args.eval_games, seed=10_000)
    wins_after = play_match(
        "sumo-ants", str(after), "random", n_games=args.eval_games, seed=20_000, progress=True
    )

    # 5. Plot: training outcomes against past selves, alpha, and the two measurements.
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (curve, bars) = plt.subplots(
        1, 2, figsize=(10, 4), layout="constrained", width_ratios=(2, 1)
    )
    history = selfplay.outcomes.history
    if history:
        steps, wins, draws, losses = zip(*history, strict=True)
        curve.plot(steps, wins, label="win rate vs past selves")
        curve.plot(steps, losses, label="loss rate vs past selves")
    knee = min(phase, args.timesteps)  # alpha falls linearly to 0 at `phase`, then stays
    curve.plot(
        [0, knee, args.timesteps], [1, 1 - knee / phase, 1 - knee / phase], "k--", label="alpha"
    )
    curve.set_xlabel("timesteps")
    curve.set_ylim(-0.05, 1.05)
    curve.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=3, frameon=False)
    curve.set_title("Sumo Ants self-play")
    bars.bar(
        ["before", "after"],
        [dense_before[0], dense_after[0]],
        yerr=[dense_before[1], dense_after[1]],
        capsize=6,
        color=["grey", "tab:blue"],
    )
    bars.set_title("exploration reward / episode\nvs a motionless ant (95% CI)")
    plot = out / "training.png"
    fig.savefig(plot, dpi=100)

    print(
        f"exploration reward per episode vs a motionless ant: before "
        f"{dense_before[0]:.0f} ± {dense_before[1]:.0f}, after {dense_after[0]:.0f} ± "
        f"{dense_after[1]:.0f} ({args.eval_games} episodes, 95% CI)"
    )
    print(f"win rate vs a random ant: before {wins_before}")
    print(f"                          after  {wins_after}")
    print(f"snapshots in {snapshots}, evaluation copies in {out / 'eval'}, plot: {plot}")


if __name__ == "__main__":
    main()
