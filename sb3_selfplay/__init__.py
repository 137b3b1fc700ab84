"""sb3-selfplay: competitive self-play for Stable-Baselines3.

Importing this package registers the gymnasium ids ``sb3_selfplay/<Game>-v0`` (gymnasium 1.x
has no plugin entry points; ``rl_zoo3 --gym-packages sb3_selfplay`` and
``gymnasium.make("sb3_selfplay:sb3_selfplay/SumoAnts-v0")`` import it).
"""

from __future__ import annotations

import sys

import gymnasium

from .view import ENV_IDS, SelfPlayEnv

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "SelfPlayEnv", "__version__", "register_envs"]


def register_envs() -> None:
    """Register every view id with gymnasium (idempotent)."""
    for env_id, spec in ENV_IDS.items():
        full_id = f"sb3_selfplay/{env_id}"
        if full_id in gymnasium.registry:
            continue
        kwargs = {"game": spec.game}
        if spec.role is not None:
            kwargs["role"] = spec.role
        gymnasium.register(id=full_id, entry_point="sb3_selfplay.view:SelfPlayEnv",
                           kwargs=kwargs)


register_envs()

if "rl_zoo3.hyperparams_opt" in sys.modules:  # imported by rl_zoo3 --gym-packages sb3_selfplay
    from .zoo import register as _register_with_rl_zoo3

    _register_with_rl_zoo3()
