"""Two-player MuJoCo games of Bansal et al. (2018).

This subpackage depends on gymnasium, mujoco, numpy and pettingzoo only (never SB3 or torch).
"""

from __future__ import annotations

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    # Headless machines: render offscreen with EGL unless the user chose a backend.
    os.environ["MUJOCO_GL"] = "egl"

from ._checks import positive_fraction, unit_interval  # noqa: E402
from .game import SYMMETRIC_ROLES, GameResult, TwoPlayerGame, mix_rewards  # noqa: E402
from .kick_and_defend import KickAndDefendGame  # noqa: E402
from .parallel import ParallelGame  # noqa: E402
from .run_to_goal import RunToGoalGame, YouShallNotPassGame  # noqa: E402
from .sumo import SumoGame  # noqa: E402

__all__ = [
    "GAMES",
    "SYMMETRIC_ROLES",
    "GameResult",
    "KickAndDefendGame",
    "ParallelGame",
    "RunToGoalGame",
    "SumoGame",
    "TwoPlayerGame",
    "YouShallNotPassGame",
    "make_game",
    "mix_rewards",
    "positive_fraction",
    "unit_interval",
]

#: game name -> (class, fixed constructor kwargs)
GAMES: dict[str, tuple[type[TwoPlayerGame], dict]] = {
    "sumo-ants": (SumoGame, {"body": "ant"}),
    "sumo-humans": (SumoGame, {"body": "humanoid"}),
    "run-to-goal-ants": (RunToGoalGame, {"body": "ant"}),
    "run-to-goal-humans": (RunToGoalGame, {"body": "humanoid"}),
    "you-shall-not-pass": (YouShallNotPassGame, {}),
    "kick-and-defend": (KickAndDefendGame, {}),
}


def make_game(
    name: str, parallel: bool = True, alpha: float = 1.0, **kwargs
) -> ParallelGame | TwoPlayerGame:
    """Build a two-player game by name: the one place a game is built from its name.

    :param name: one of :data:`GAMES` (``"sumo-ants"``, ``"sumo-humans"``, ...).
    :param parallel: return the PettingZoo Parallel face (default) or the raw game.
    :param alpha: dense-reward weight of the Parallel face.
    :param kwargs: game keyword arguments (``randomization``, ``render_mode``, ...).
    """
    if name not in GAMES:
        raise ValueError(f"unknown game {name!r}; expected one of {sorted(GAMES)}")
    cls, fixed = GAMES[name]
    game = cls(**fixed, **kwargs)
    return ParallelGame(game, alpha=alpha) if parallel else game
