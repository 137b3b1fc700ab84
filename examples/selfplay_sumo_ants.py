"""Self-play on Sumo Ants with PPO, top to bottom.

The learner plays frozen snapshots of its own past selves (opponent sampling with ``delta``),
with the exploration reward annealed from 1 to 0. Prints the win rate against a random ant
before and after training and saves a plot of the training outcomes.

    python examples/selfplay_sumo_ants.py                         # about 4 minutes on 2 cores
    python examples/selfplay_sumo_ants.py --quick                  # about a minute
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

try:
    import matplotlib
except ImportError:
    raise SystemExit("this example plots with matplotlib, an extra of sb3-selfplay: "
                     "pip install 'sb3-selfplay[examples]'") from None

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize  # noqa: E402

import sb3_selfplay  # noqa: E402,F401  (registers the envs)
from sb3_selfplay.callbacks import SelfPlayCallback  # noqa: E402
from sb3_selfplay.evaluate import play_match  # noqa: E402
from sb3_selfplay.policies import mlp_policy_kwargs  # noqa: E402
from sb3_selfplay.store import SnapshotStore  # noqa: E402


def main() -> None:
    torch.set_num_threads(1)  # small networks: threads only contend with the env workers
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=60_000)
    parser.add_argument("--n-envs", type=int, default=2)
    parser.add_argument("--n-steps", type=int, default=1024, help="rollout length per env")
    parser.add_argument("--delta", type=float, default=0.0, help="0 is best for Ant (paper)")
    parser.add_argument("--eval-games", type=int, default=50)
    parser.add_argument("--out", default="runs/sumo_ants")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="short run for a smoke test")
    args = parser.parse_args()
    if args.quick:
        args.timesteps, args.n_steps, args.eval_games = 4096, 512, 10

    out = Path(args.out)
    snapshots = out / "snapshots"
    if snapshots.exists():  # a fresh store: snapshots of an earlier run are other players
        shutil.rmtree(snapshots)
    out.mkdir(parents=True, exist_ok=True)

    # 1. Environments: the learner's seat of Sumo Ants; opponents come from the snapshot store
    #    once training starts (SelfPlayCallback points the envs at it).
    venv = make_vec_env("sb3_selfplay/SumoAnts-v0", n_envs=args.n_envs, seed=args.seed,
                        vec_env_cls=SubprocVecEnv if args.n_envs > 1 else None,
                        env_kwargs={"delta": args.delta, "seat": "random"})
    venv = VecNormalize(venv, norm_reward=True, clip_obs=10.0)

    # 2. The paper's MLP policy (2 x 128, separate policy and value nets) on PPO.
    model = PPO("MlpPolicy", venv, n_steps=args.n_steps, batch_size=256, n_epochs=6,
                learning_rate=3e-4, gamma=0.995, gae_lambda=0.95, clip_range=0.2,
                policy_kwargs=mlp_policy_kwargs(), seed=args.seed, verbose=0)

    # 3. Self-play: snapshot every rollout, anneal alpha over the first 40% of training.
    selfplay = SelfPlayCallback(str(snapshots), anneal_timesteps=int(0.4 * args.timesteps),
                                delta=args.delta)

    store = SnapshotStore(snapshots)
    before = store.save_model(model, vec_normalize=venv, name="eval")
    result_before = play_match("sumo-ants", str(before.path), "random", n_games=args.eval_games,
                               seed=10_000, progress=True)
    print(f"before training, vs random ant: {result_before}")

    model.learn(args.timesteps, callback=selfplay, progress_bar=True)

    after = store.save_model(model, vec_normalize=venv, name="eval")
    result_after = play_match("sumo-ants", str(after.path), "random", n_games=args.eval_games,
                              seed=10_000, progress=True)
    venv.close()
    print(f"after {args.timesteps} timesteps, vs random ant: {result_after}")

    # 4. Plot what happened during training.
    history = selfplay.outcomes.history
    fig, ax = plt.subplots(figsize=(7, 4))
    if history:
        steps, wins, draws, losses = zip(*history, strict=True)
        ax.plot(steps, wins, label="win rate vs past selves")
        ax.plot(steps, draws, label="draw rate")
        ax.plot(steps, losses, label="loss rate")
    anneal = selfplay.annealing
    ax.plot([0, anneal.timesteps, args.timesteps], [1, 0, 0], "k--", label="alpha")
    ax.set_xlabel("timesteps")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(f"Sumo Ants self-play; vs random: {result_before.win_rate:.0%} -> "
                 f"{result_after.win_rate:.0%}")
    ax.legend()
    fig.tight_layout()
    plot = out / "training.png"
    fig.savefig(plot, dpi=100)
    print(f"win rate vs random: before {result_before.win_rate:.1%}, "
          f"after {result_after.win_rate:.1%}")
    print(f"snapshots in {snapshots}, plot saved to {plot}")


if __name__ == "__main__":
    main()
