"""sb3-selfplay: competitive self-play for Stable-Baselines3."""
