"""Overhead of the single-agent view over the raw physics, per game, measured in one run.

For each of the six games the view (learner seat 0, a ``"zero"`` opponent) is timed against
``frame_skip`` plain ``mujoco.mj_step`` calls on the same scene: the same ``MjModel`` and an own
``MjData`` copied from the game's state after reset, driven with the same actions, so both follow
the same trajectory (checked). The two are interleaved step by step, alternating which goes
first, so that drift and load of the machine hit both alike; per block of ``--steps`` agent steps
the mean times are taken, and the medians over ``--blocks`` blocks are reported.
Target: view / raw <= 1.3.

Usage::

    python benchmarks/env_step.py [--steps 300] [--blocks 10] [--games sumo-ants ...]
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np
from _common import machine_description, view_kwargs
from sb3_selfplay.envs import GAMES

from sb3_selfplay.view import SelfPlayEnv

TARGET = 1.3


def bench_game(name: str, steps: int, blocks: int, seed: int = 0) -> tuple[float, float, float]:
    """Median µs per agent step of the view and of ``frame_skip`` raw ``mj_step`` calls, and the
    median over blocks of their ratio.

    :param name: game name.
    :param steps: agent steps per timed block.
    :param blocks: number of (view, raw) block pairs.
    :param seed: reset seed.
    """
    # A long episode so that no reset falls inside a timed block; randomization 0 keeps every
    # episode the same.
    env = SelfPlayEnv(
        game=name, opponent="zero", randomization=0.0, max_steps=10**9, **view_kwargs(name)
    )
    game = env.game
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps, *env.action_space.shape)).astype(np.float32)
    actions *= env.action_space.high
    env.reset(seed=seed)
    model = game.model
    start_state = mujoco.MjData(model)  # the game's state right after reset
    mujoco.mj_copyData(start_state, model, game.data)
    raw = mujoco.MjData(model)
    frame_skip = game.frame_skip
    ctrl_ids = game.agents[0].actuator_ids

    perf = time.perf_counter
    mj_step = mujoco.mj_step

    def run_block(view_first: bool) -> tuple[float, float]:
        """One episode segment; each agent step is timed for the view and for the raw copy,
        interleaved step by step (the order alternates) so that both see the same machine."""
        env.reset(seed=seed)
        mujoco.mj_copyData(raw, model, start_state)
        step, ctrl = env.step, raw.ctrl
        view_total = raw_total = 0.0
        for i, action in enumerate(actions):
            for part in (0, 1) if (i % 2 == 0) == view_first else (1, 0):
                if part == 0:
                    t0 = perf()
                    step(action)
                    view_total += perf() - t0
                else:
                    t0 = perf()
                    ctrl[ctrl_ids] = action
                    for _ in range(frame_skip):
                        mj_step(model, raw)
                    raw_total += perf() - t0
        return view_total / steps, raw_total / steps

    run_block(True)  # warm-up
    results = [run_block(block % 2 == 0) for block in range(blocks)]
    if not np.array_equal(raw.qpos, game.data.qpos):
        raise RuntimeError(f"{name}: the raw copy left the view's trajectory")
    ratios = [v / r for v, r in results]
    view_us = statistics.median(v for v, _ in results) * 1e6
    raw_us = statistics.median(r for _, r in results) * 1e6
    env.close()
    return view_us, raw_us, statistics.median(ratios)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="agent steps per timed block")
    parser.add_argument(
        "--blocks",
        type=int,
        default=10,
        help="timed blocks (each an episode segment from the same start)",
    )
    parser.add_argument("--games", nargs="*", default=list(GAMES), choices=list(GAMES))
    args = parser.parse_args(argv)
    print(f"machine: {machine_description()}")
    print(f"{'game':<20} {'view µs':>10} {'raw µs':>10} {'ratio':>7}  target <= {TARGET}")
    failed = 0
    for name in args.games:
        view_us, raw_us, ratio = bench_game(name, args.steps, args.blocks)
        verdict = "PASS" if ratio <= TARGET else "FAIL"
        failed += verdict == "FAIL"
        print(f"{name:<20} {view_us:>10.1f} {raw_us:>10.1f} {ratio:>7.3f}  {verdict}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
