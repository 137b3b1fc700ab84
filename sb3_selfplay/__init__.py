"""sb3-selfplay: competitive self-play for Stable-Baselines3.

Importing this package registers the gymnasium ids ``sb3_selfplay/<Game>-v0`` (gymnasium 1.x
has no plugin entry points; ``rl_zoo3 --gym-packages sb3_selfplay`` and
``gymnasium.make("sb3_selfplay:sb3_selfplay/SumoAnts-v0")`` import it). Registration is cheap:
torch and SB3 are imported when a view is made (or :class:`SelfPlayEnv` is first used), so
``import sb3_selfplay.envs`` stays free of them.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

from .registration import ENV_IDS, register_envs

if TYPE_CHECKING:
    from .view import SelfPlayEnv

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "SelfPlayEnv", "__version__", "register_envs"]


def __getattr__(name: str) -> Any:
    # SelfPlayEnv lives with SB3-facing code (opponents, snapshots): import it on first use
    if name == "SelfPlayEnv":
        from .view import SelfPlayEnv

        return SelfPlayEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


register_envs()

if "rl_zoo3.hyperparams_opt" in sys.modules:  # imported by rl_zoo3 --gym-packages sb3_selfplay
    from .zoo import register as _register_with_rl_zoo3

    _register_with_rl_zoo3()
