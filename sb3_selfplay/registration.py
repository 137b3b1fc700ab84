"""The registered gymnasium ids and what each one plays, without importing torch or SB3.

Registration only records entry-point strings: the view module (and with it torch, SB3 and
sb3-contrib) is imported when an env is made, not when ``sb3_selfplay`` is imported.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium

__all__ = ["ENTRY_POINT", "ENV_IDS", "NAMESPACE", "ViewSpec", "register_envs"]

#: the gymnasium namespace of every registered id
NAMESPACE = "sb3_selfplay"
#: what ``gymnasium.make`` imports to build a view
ENTRY_POINT = "sb3_selfplay.view:SelfPlayEnv"


@dataclass(frozen=True)
class ViewSpec:
    """What a registered id plays: the game and the learner's role.

    :param game: game name (a key of :data:`sb3_selfplay.envs.GAMES`).
    :param role: the learner's role in an asymmetric game; ``None`` in a symmetric game, where
        the seat is chosen with the view's ``seat`` kwarg.
    """

    game: str
    role: str | None


#: registered gymnasium id (without the ``sb3_selfplay/`` namespace) -> view spec
ENV_IDS: dict[str, ViewSpec] = {
    "SumoAnts-v0": ViewSpec("sumo-ants", None),
    "SumoHumans-v0": ViewSpec("sumo-humans", None),
    "RunToGoalAnts-v0": ViewSpec("run-to-goal-ants", None),
    "RunToGoalHumans-v0": ViewSpec("run-to-goal-humans", None),
    "YouShallNotPassRunner-v0": ViewSpec("you-shall-not-pass", "runner"),
    "YouShallNotPassBlocker-v0": ViewSpec("you-shall-not-pass", "blocker"),
    "KickAndDefendKicker-v0": ViewSpec("kick-and-defend", "kicker"),
    "KickAndDefendKeeper-v0": ViewSpec("kick-and-defend", "keeper"),
}


def register_envs() -> None:
    """Register every view id with gymnasium (idempotent; imports nothing heavy)."""
    for env_id, spec in ENV_IDS.items():
        full_id = f"{NAMESPACE}/{env_id}"
        if full_id in gymnasium.registry:
            continue
        kwargs: dict[str, str] = {"game": spec.game}
        if spec.role is not None:
            kwargs["role"] = spec.role
        gymnasium.register(id=full_id, entry_point=ENTRY_POINT, kwargs=kwargs)
