"""Record a short match (random vs random) of one of the registered games as a video.

Usage::

    python examples/record_match.py --env sb3_selfplay/SumoHumans-v0 --steps 200 --out match.mp4

Headless machines render offscreen with EGL (``MUJOCO_GL=egl``, the default when there is no
display); the video is written with imageio's ffmpeg plugin (``pip install 'sb3-selfplay[video]'``)
at the env's ``metadata["render_fps"]`` (real time: ``1 / dt``).
"""

from __future__ import annotations

import argparse
import os

import gymnasium

try:
    import imageio.v2 as imageio
except ImportError:
    raise SystemExit(
        "this example writes videos with imageio, an extra of sb3-selfplay: "
        "pip install 'sb3-selfplay[video]'"
    ) from None

import sb3_selfplay  # noqa: F401  (registers the sb3_selfplay/... ids)


def record(env_id: str, steps: int, out: str, seed: int, fps: int | None = None) -> int:
    """Play ``steps`` agent steps (new episodes as needed) and write every frame to ``out``.

    :return: the number of frames written.
    """
    env = gymnasium.make(env_id, render_mode="rgb_array", opponent="random")
    fps = fps or env.metadata["render_fps"]
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    frames = 0
    with imageio.get_writer(out, fps=fps, macro_block_size=1) as writer:
        writer.append_data(env.render())
        frames += 1
        for _ in range(steps):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            writer.append_data(env.render())
            frames += 1
            if terminated or truncated:
                print(f"episode over: learner {info['outcome']} ({info.get('end_reason', '')})")
                obs, info = env.reset()
    env.close()
    return frames


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--env",
        default="sb3_selfplay/SumoAnts-v0",
        help="registered id, e.g. sb3_selfplay/KickAndDefendKicker-v0",
    )
    parser.add_argument("--steps", type=int, default=150, help="agent steps to record")
    parser.add_argument("--out", default="match.mp4", help="video file to write")
    parser.add_argument("--seed", type=int, default=0, help="seed of the match")
    parser.add_argument(
        "--fps",
        type=int,
        default=None,
        help="frame rate (default: the env's render_fps, real time)",
    )
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be >= 1")
    frames = record(args.env, args.steps, args.out, args.seed, args.fps)
    print(f"wrote {frames} frames to {os.path.abspath(args.out)}")


if __name__ == "__main__":
    main()
