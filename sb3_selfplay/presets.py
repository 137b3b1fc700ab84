"""The training recipe: one preset of hyperparameters that every entry point reads.

The CLI (``sb3-selfplay train``), :class:`~sb3_selfplay.trainer.SelfPlayTrainer`, the rl-zoo3
files in ``zoo_configs/`` (generated from here: ``python -m sb3_selfplay.presets zoo_configs``)
and the examples all start from :func:`preset`. ``docs/hyperparameters.md`` lists each value
next to the paper's and says why they differ.

Bansal et al. (2018) trained on 409,600 samples per iteration with minibatches of 5,120 on 4
GPUs; this recipe is sized for one CPU machine, so batches and rollouts are smaller, the
learning rate is lower to match, and the annealing and curriculum lengths are given in
timesteps of this smaller scale.
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path
from typing import Any

from .registration import ENV_IDS

__all__ = [
    "ALGOS",
    "PAPER",
    "PRESET_KEYS",
    "SEATS",
    "ZOO_ALGOS",
    "algo_kwargs",
    "policy_kwargs",
    "preset",
    "write_zoo_configs",
]

#: the algorithms of the recipe: SB3's PPO with an MLP, sb3-contrib's RecurrentPPO with an LSTM
ALGOS = ("ppo", "recurrentppo")
#: rl-zoo3's names of :data:`ALGOS`
ZOO_ALGOS = {"ppo": "ppo", "recurrentppo": "ppo_lstm"}

_COMMON: dict[str, Any] = {
    "n_envs": 4,  # measured: 4 envs in one process beat 2 subprocess workers on 2 cores
    "vec_env": "dummy",
    "learning_rate": 3e-4,
    "gamma": 0.995,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    # PPO's early stop of an update's epochs once the KL to the rollout's policy passes
    # 1.5 x this (SB3's target_kl); None: all epochs. Per game in _TARGET_KL
    "target_kl": None,
    # the learning rate falls linearly to learning_rate_final over learning_rate_timesteps of
    # each policy's own count (callbacks.LearningRateDecay); None: a constant rate
    "learning_rate_final": None,
    "learning_rate_timesteps": None,
    "width": 128,
    # initial log std of the Gaussian policy; see docs/hyperparameters.md
    "log_std_init": -1.0,
    # SB3's generalized state-dependent exploration (gSDE, Raffin et al. 2022): the noise is a
    # linear function of the policy's last hidden layer, drawn again every sde_sample_freq
    # steps (-1: once per rollout), so it changes with the state instead of at every step. Its
    # std sums over the 128 hidden units: log_std_init -3 with it gives about the std of -1
    # without it (0.33 against 0.37 on an untrained Sumo Ants policy)
    "use_sde": False,
    "sde_sample_freq": -1,
    "snapshot_every": 1,
    # α (the exploration reward's weight) goes from alpha_start to alpha_end over
    # anneal_timesteps and stays at alpha_end after; the paper: 1 to 0
    "alpha_start": 1.0,
    "alpha_end": 0.0,
    # the opponent's mass scale at the start (a handicap, callbacks.OpponentHandicap; not the
    # paper's): it rises linearly to 1 over curriculum_timesteps. 1: the game as is
    "opponent_mass_start": 1.0,
    # timesteps the randomization stays at 0 before it rises over curriculum_timesteps (not the
    # paper's: RandomizationCurriculum's delay_timesteps). 0: it rises from the start
    "curriculum_delay_timesteps": 0,
    # VecNormalize's epsilon, added to every feature's variance before the square root (SB3's
    # default). A larger value is a floor: a feature constant so far (the ring's radius, a
    # motionless opponent's place, in a world without randomization) then moves its input by
    # change / sqrt(epsilon) when the curriculum starts, instead of to the clip
    "norm_epsilon": 1e-8,
    # keyword arguments of the game (reward weights...), passed to every env of the run
    "game_kwargs": {},
    # built-in players mixed into the opponent draw, name -> share of episodes; the paper: none
    "fixed_opponents": {},
    # an opponent curriculum (callbacks.FixedOpponentSchedule; not the paper's): the mix of
    # built-in players starts at fixed_opponents_start (e.g. {"zero": 1.0}), holds it
    # fixed_opponents_delay_timesteps, then moves to fixed_opponents over
    # fixed_opponents_timesteps. None: fixed_opponents from the start
    "fixed_opponents_start": None,
    "fixed_opponents_timesteps": None,
    "fixed_opponents_delay_timesteps": 0,
    # who plays the two seats of a symmetric game: "shared" (one policy, a random seat every
    # episode) or "separate" (one policy per seat); per game in _GAME_RECIPES
    "seats": "shared",
    # how many of a member's n_envs are seats of self-matches (self_match.SelfMatchVecEnv;
    # not the paper's): games in which the member plays both seats with its current policy,
    # two samples a game step, next to views against snapshot opponents. Even; needs one
    # policy for both seats ("seats": "shared") of a symmetric game and envs in the member's
    # process (vec_env "dummy" or "thread"). 0: every env is a view
    "self_match_envs": 0,
    # timesteps the self-matches' seats play views (drawn opponents, the opponent curriculum)
    # before they turn to their matches (self_match.SelfMatchStart). 0: from the start
    "self_match_start_timesteps": 0,
}
_BY_ALGO: dict[str, dict[str, Any]] = {
    "ppo": {"n_steps": 1024, "batch_size": 512, "n_epochs": 6},
    # 512 >= the 500-step episodes, so every rollout holds a whole episode for GAE
    "recurrentppo": {"n_steps": 512, "batch_size": 512, "n_epochs": 3},
}
#: timesteps over which alpha goes from 1 to 0 (and randomization from 0 to 1). Measured
#: (docs/benchmarks.md): over 1M, Run to Goal Ants lost its running once alpha reached 0 before
#: any ant reached a goal (2% wins vs random after an hour); over 3M it won 25-28% vs random.
_ANNEAL_TIMESTEPS = 3_000_000
#: the paper anneals Kick and Defend twice as long (1000 iterations instead of 500)
_ANNEAL_FACTOR = {"kick-and-defend": 2}
#: delta of opponent sampling: the paper found 0 best for ants, 0.5 for humanoids (Tables 1-2)
_DELTA = {"ant": 0.0, "humanoid": 0.5}
#: KL bound of an update (SB3's ``target_kl``) where one was measured to help. Measured
#: (docs/benchmarks.md, fifth round): without it Run to Goal Ants' updates reached approx_kl
#: 0.1-0.27 and a clip fraction of 0.5-0.6 once alpha had fallen; with 0.03 the hour ended at
#: 75% against zero (68% without) and was as good or better at 6 of its 7 later checkpoints.
#: Sumo Ants with 0.03 (twenty-eighth round, one seed) ended lower (22% against zero over 200
#: games; without it 30%) and keeps every epoch, as the other games and the LSTM (unmeasured).
_TARGET_KL = {"run-to-goal-ants": 0.03}
#: PPO's rollout length per env (``n_steps``) where one was measured to help, for the MLP only
#: (the LSTM's 512 covers an episode and is unmeasured here). Measured (docs/benchmarks.md,
#: twenty-sixth round): Run to Goal Ants with rollouts of 8,192 steps (2048 x 4 envs) instead
#: of 4,096 ended two one-hour seeds at 83% and 72% against ``zero`` over 200 games each (the
#: 4,096 hours of the same seeds: 63% and 72%) and at 90% and 92% against ``random`` (85%,
#: 80%); rollouts of 2,048 (twenty-fifth round) ended at 42% against ``zero``. Rollouts of
#: 16,384 (``n_steps`` 4096, thirtieth and thirty-first rounds, the same two seeds) ended them
#: at 86.5% and 79.5% against ``zero`` (83% of 400 games, where 8,192 had 78%) and at 92% and
#: 94% against ``random``, slower in the first half hour: Run to Goal Ants' preset since. A
#: third seed (thirty-second round, seed 2) ended at 76.5% (its 8,192 hour: 82%): over three
#: seeds 81% (485 of 600) against 8,192's 79% (474 of 600), no difference 600 games show.
#: Sumo Ants with 8,192 (twenty-seventh round, two one-hour seeds, 40 games a checkpoint)
#: ended at 38% and 20% against ``zero`` (the 4,096 hours of the same seeds: 25% and 8%) and
#: at 32% and 40% against ``random`` (38%, 28%); both Sumo targets are still missed. With
#: 16,384 (thirtieth round, seed 0) it ended lower (20% and 44% over 200 games; 8,192: 30%, 46%).
_N_STEPS = {"run-to-goal-ants": 4096, "sumo-ants": 2048}
#: Each game's own keys over the ones above, for both algorithms; every other game keeps them.
#:
#: Run to Goal plays a policy per seat, as the paper's released Run to Goal agents. Measured
#: (docs/benchmarks.md): a Run to Goal Ants policy fixed to one seat ran toward its goal several
#: times faster per sample than one drawing its seat, which must learn both directions. Sumo's
#: seats are alike (the ring is round) and each released Sumo agent is one file for both seats,
#: so Sumo Humans shares one policy; so does Sumo Ants' own recipe (below), through the ring's
#: half turn, since the fortieth round (before it, a policy per seat).
#:
#: Sumo Ants' own recipe (not the paper's). Measured with the MLP (docs/benchmarks.md, tenth to
#: eighteenth rounds): with the paper's recipe (one shared policy, alpha 1 -> 0, the paper's
#: dense reward) every Sumo Ants hour stayed at 5-8% against ``zero`` and 7-20% against
#: ``random``. This one (then a policy per seat, alpha held at 0.5, an opponent curriculum: every
#: episode against a lightened ``zero`` for 1M timesteps per policy, then 25%, the opponent's
#: mass 0.25 -> 1 and the randomization held at 0 for 1M then 0 -> 1 over 2M, a floor under
#: the normalization, and shaping terms that pay for closing in, pushing, standing and the
#: reset noise in the fixed world) ended its hour at 8-25% against ``zero`` (mean 17%) and
#: 28-38% against ``random`` (mean 32%) over three seeds; both targets (60%, 70%) are missed.
#: An entropy bonus of 0.005 (thirty-sixth round, seed 0, two hours side by side on one core
#: each, 2.54M timesteps a policy) ended at 20% against ``zero`` and 44% against ``random`` over
#: 200 games where the same hour without it ended at 10% and 28%, its std held at 0.37-0.38
#: (without: 0.37 -> 0.21); a second seed (thirty-seventh round) ended level, so over both
#: seeds, 400 games each, 21% and 39% with it against 15% and 34% without. Its two-core hour
#: (thirty-eighth round, seed 0, 11.71M timesteps): 28% and 50%. 0.01 (twenty-first round)
#: had raised the std to 0.85. α is held at 0.5: falling to 0.2 over 4M timesteps a policy
#: (thirty-ninth round, seed 2, 95 minutes on one core beside the preset) ended at 30% and 50%
#: where the preset ended at 36% and 54% (a second 200 games against ``zero``: 34% and 31%).
#: One policy for both seats through the ring's half turn (``seats`` shared,
#: ``seat_symmetric_observation``; fortieth round, seed 3, 95 minutes on one core beside the
#: per-seat preset, 6.8M timesteps each) ended at 36% against ``zero`` and 52% against
#: ``random`` over 200 games where the per-seat pair ended at 31% and 42%, and it found the
#: push earlier (50% of 40 against ``zero`` at the hour's mark, the pair 25%): the preset
#: since, on one seed. Without the half turn one policy for both seats does not learn the game
#: (thirty-third round: 2% and 19%), so the two keys go together.
#: The push term at 10 instead of 3 (forty-third round, seeds 7 and 8, side by side with the
#: preset) ended at 23% against ``zero`` and 40% against ``random`` over 400 games where the
#: preset ended at 28% and 43%, with more of the learner's own falls: it stays at 3. The
#: survive term counting the ant as standing from 0.40 above the ring (``healthy_z``) instead
#: of 0.28, under the fall line at 0.30 (forty-fourth round, seeds 7-9), ended at 25% against
#: ``zero`` and 42% against ``random`` over 600 games (the preset's runs of the same seeds:
#: 28% and 43%) and lost more games to ``zero`` (91 against 81): the body's 0.28 stays.
#: γ 0.999 instead of 0.995 (forty-fifth round, seeds 10 and 11, side by side with the preset,
#: 3.85M-4.01M timesteps each): a draw costs the sparse -1000 at the time limit, which 0.995
#: discounts to 0.08 from the start (0.999: 0.61). It ended at 34% against ``zero`` (30%-39%) and
#: 52% against ``random`` (47%-57%) over 400 games where the preset ended at 24% and 43%, with
#: fewer draws: the preset since. γ 0.99 (twenty-ninth round) had ended lower; 0.9995
#: (forty-sixth round, seeds 12 and 13 beside the preset) ended at 36% and 47% over 400 games
#: where the preset ended at 34% and 47%, with more losses to ``zero`` (77 against 46): 0.999
#: stays.
#:
#: Run to Goal Ants' own terms (not the paper's): α falls to 0.2 instead of 0, and the survive
#: term is 4 instead of the ant's 1, so standing still pays 0.8 a step after the annealing.
#: Measured (docs/benchmarks.md, twenty-second round, three one-hour seeds against the three
#: hours of the recipe before): against ``random`` 95/78/90% at the end (mean 88%; before
#: 68/72/82%, mean 74%), against ``zero`` 78/75/75% (mean 76%; before 85/75/60%, mean 73%),
#: and no loss to ``zero`` at any checkpoint of two of the three. Over 200 games a run at the end
#: (twenty-fourth round, ``benchmarks/final_games.py``, three hours): 68% against ``zero``
#: (65%-72%) and 82% against ``random``; the 80% target is missed. With rollouts of 8,192 as
#: well (:data:`_N_STEPS`, twenty-sixth round) two hours end at 83% and 72%, and a third
#: (twenty-eighth round) at 82%: 79% together (76%-82%), the target reached in two of three.
_GAME_RECIPES: dict[str, dict[str, Any]] = {
    "run-to-goal-ants": {
        "seats": "separate",
        "alpha_end": 0.2,
        "game_kwargs": {"healthy_reward": 4.0},
    },
    "run-to-goal-humans": {"seats": "separate"},
    "sumo-ants": {
        "seats": "shared",
        "gamma": 0.999,
        "ent_coef": 0.005,
        "alpha_start": 0.5,
        "alpha_end": 0.5,
        "opponent_mass_start": 0.25,
        "fixed_opponents": {"zero": 0.25},
        "fixed_opponents_start": {"zero": 1.0},
        "fixed_opponents_delay_timesteps": 1_000_000,
        "fixed_opponents_timesteps": 1_000_000,
        "curriculum_timesteps": 2_000_000,
        "curriculum_delay_timesteps": 1_000_000,
        "norm_epsilon": 0.01,
        "game_kwargs": {
            "gap_cost_weight": 1.0,
            "push_reward_weight": 3.0,
            "reset_noise_floor": 1.0,
            "healthy_reward": 4.0,
            "seat_symmetric_observation": True,
        },
    },
}

#: values of the ``seats`` key
SEATS = ("shared", "separate")

#: every key :func:`preset` returns
PRESET_KEYS = tuple(
    sorted({*_COMMON, *_BY_ALGO["ppo"], "delta", "anneal_timesteps", "curriculum_timesteps"})
)

#: the paper's values, for the table in docs/hyperparameters.md
PAPER: dict[str, Any] = {
    "learning_rate": 1e-3,
    "gamma": 0.995,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "n_epochs": "6 (MLP), 3 (LSTM)",
    "batch_size": 5120,
    "rollout": 409_600,
    "width": 128,
    "delta": "0 (ant), 0.5 (humanoid)",
    "anneal": "500 iterations (1000 for Kick and Defend)",
    "curriculum": "on (section 5.4.1), schedule not given",
}


def _short(env_id: str) -> str:
    short = env_id.split("/", 1)[1] if env_id.startswith("sb3_selfplay/") else env_id
    if short not in ENV_IDS:
        valid = ", ".join(f"sb3_selfplay/{name}" for name in ENV_IDS)
        raise ValueError(f"unknown env id {env_id!r}; valid ids: {valid}")
    return short


def preset(env_id: str, algo: str = "ppo") -> dict[str, Any]:
    """The recipe's hyperparameters for one env id and algorithm.

    :param env_id: a registered id, with or without the ``sb3_selfplay/`` namespace
    :param algo: ``"ppo"`` (MLP) or ``"recurrentppo"`` (LSTM)
    :return: a fresh dict with the keys :data:`PRESET_KEYS`
    :raises ValueError: for an unknown id or algorithm
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; expected one of {list(ALGOS)}")
    game = ENV_IDS[_short(env_id)].game
    body = "ant" if game.endswith("-ants") else "humanoid"
    anneal = _ANNEAL_TIMESTEPS * _ANNEAL_FACTOR.get(game, 1)
    values = {**copy.deepcopy(_COMMON), **_BY_ALGO[algo]}
    values.update(delta=_DELTA[body], anneal_timesteps=anneal, curriculum_timesteps=anneal)
    values["target_kl"] = _TARGET_KL.get(game) if algo == "ppo" else None  # LSTM: unmeasured
    if algo == "ppo":
        values["n_steps"] = _N_STEPS.get(game, values["n_steps"])
    values.update(copy.deepcopy(_GAME_RECIPES.get(game, {})))
    return values


def policy_kwargs(algo: str, width: int = 128, log_std_init: float = 0.0) -> dict[str, Any]:
    """The paper's networks (:mod:`sb3_selfplay.policies`) for ``algo`` at ``width`` units.

    :param algo: ``"ppo"`` or ``"recurrentppo"``
    :param width: hidden units (the LSTM's size for ``"recurrentppo"``)
    :param log_std_init: initial log standard deviation of the Gaussian policy (SB3's default
        is 0: a standard deviation of 1, the whole action range)
    :return: ``policy_kwargs`` for SB3
    """
    from .policies import lstm_policy_kwargs, mlp_policy_kwargs

    kwargs = mlp_policy_kwargs(width) if algo == "ppo" else lstm_policy_kwargs(width)
    kwargs["log_std_init"] = float(log_std_init)
    return kwargs


#: preset keys that are PPO / RecurrentPPO constructor arguments of the same name
_ALGO_KEYS = (
    "n_steps",
    "batch_size",
    "n_epochs",
    "learning_rate",
    "gamma",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
)


def algo_kwargs(values: dict[str, Any], algo: str) -> dict[str, Any]:
    """The PPO / RecurrentPPO constructor arguments of a preset, networks included.

    :param values: a preset (see :func:`preset`), possibly with overrides
    :param algo: ``"ppo"`` or ``"recurrentppo"``
    :return: keyword arguments for ``PPO(policy, env, **kwargs)``
    """
    kwargs = {key: values[key] for key in _ALGO_KEYS}
    # a run recorded before the gSDE keys existed resumes as it was made: without gSDE
    for key in ("use_sde", "sde_sample_freq"):
        kwargs[key] = values.get(key, _COMMON[key])
    target_kl = values.get("target_kl")
    kwargs["target_kl"] = None if target_kl is None else float(target_kl)
    kwargs.update(
        n_steps=int(kwargs["n_steps"]),
        batch_size=int(kwargs["batch_size"]),
        n_epochs=int(kwargs["n_epochs"]),
        learning_rate=float(kwargs["learning_rate"]),
        use_sde=bool(kwargs["use_sde"]),
        sde_sample_freq=int(kwargs["sde_sample_freq"]),
    )
    kwargs["policy_kwargs"] = policy_kwargs(
        algo, int(values["width"]), float(values["log_std_init"])
    )
    return kwargs


# ----------------------------------------------------------------------- rl-zoo3 files
_ZOO_HEADER = """\
# rl-zoo3 hyperparameters for sb3-selfplay ({what}). GENERATED from sb3_selfplay/presets.py:
#   python -m sb3_selfplay.presets zoo_configs
# Train:
#   python -m rl_zoo3.train --algo {zoo_algo} --env sb3_selfplay/SumoAnts-v0 \\
#       --gym-packages sb3_selfplay --conf-file zoo_configs/{file}
# SelfPlayCallback snapshots every rollout into <log folder>/snapshots (each run and each
# -optimize trial its own) and points the envs at that store. Symmetric games
# train with seat "random" so each snapshot can play either seat (rl-zoo3 trains one model, so
# Run to Goal and Sumo Ants play both seats here; `sb3-selfplay train` trains one policy per
# seat, the preset's `seats: separate`). An asymmetric id trains one role; its snapshots
# never play the other role, so it faces the initial opponent unless opponent_dir names a
# store of the other role (`sb3-selfplay train` trains both roles).
# docs/hyperparameters.md compares every value with the paper's.
"""


def _zoo_entry(env_id: str, algo: str, values: dict[str, Any]) -> list[str]:
    spec = ENV_IDS[env_id]
    width = values["width"]
    log_std = float(values["log_std_init"])
    if algo == "ppo":
        kwargs = (
            f'"dict(net_arch=dict(pi=[{width}, {width}], vf=[{width}, {width}]), '
            f'activation_fn=nn.Tanh, log_std_init={log_std})"'
        )
        policy = "MlpPolicy"
    else:
        kwargs = (
            "\"dict(__import__('sb3_selfplay.policies', fromlist=['lstm_policy_kwargs'])"
            f'.lstm_policy_kwargs({width}), log_std_init={log_std})"'
        )
        policy = "MlpLstmPolicy"
    env_kwargs = [f"    delta: {values['delta']}"]
    if spec.role is None:
        env_kwargs.append("    seat: random")
    env_kwargs += [f"    {key}: {value}" for key, value in values["game_kwargs"].items()]
    if values["fixed_opponents"]:
        env_kwargs.append(f"    fixed_opponents: {json.dumps(values['fixed_opponents'])}")
    # written only where not the preset's (SB3's default)
    norm_epsilon = float(values["norm_epsilon"])
    epsilon = "" if norm_epsilon == _COMMON["norm_epsilon"] else f", epsilon={norm_epsilon!r}"
    lines = [
        f"sb3_selfplay/{env_id}:",
        f"  n_envs: {values['n_envs']}",
        "  n_timesteps: !!float 2e7",
        f"  policy: '{policy}'",
        f'  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0{epsilon})"',
        "  env_kwargs:",
        *env_kwargs,
    ]
    for key in ("n_steps", "batch_size", "n_epochs"):
        lines.append(f"  {key}: {values[key]}")
    lines.append(f"  learning_rate: !!float {values['learning_rate']:g}")
    for key in ("gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef", "max_grad_norm"):
        lines.append(f"  {key}: {values[key]}")
    if values["target_kl"] is not None:
        lines.append(f"  target_kl: {values['target_kl']}")
    if values["use_sde"]:  # written only where on (SB3's default is off)
        lines.append("  use_sde: True")
        lines.append(f"  sde_sample_freq: {int(values['sde_sample_freq'])}")
    lines += [
        f"  policy_kwargs: {kwargs}",
        "  callback:",
        "    - sb3_selfplay.callbacks.SelfPlayCallback:",
        f"        anneal_timesteps: {values['anneal_timesteps']}",
        f"        curriculum_timesteps: {values['curriculum_timesteps']}",
        f"        snapshot_every: {values['snapshot_every']}",
    ]
    if int(values["curriculum_delay_timesteps"]):
        lines.append(f"        curriculum_delay_timesteps: {values['curriculum_delay_timesteps']}")
    # written only where not the paper's (alpha 1 -> 0, no handicap)
    for key in ("alpha_start", "alpha_end", "opponent_mass_start"):
        if float(values[key]) != _COMMON[key]:
            lines.append(f"        {key}: {float(values[key])}")
    if values["fixed_opponents_start"] is not None:
        lines += [
            f"        fixed_opponents_start: {json.dumps(values['fixed_opponents_start'])}",
            f"        fixed_opponents_end: {json.dumps(values['fixed_opponents'])}",
            f"        fixed_opponents_timesteps: {values['fixed_opponents_timesteps']}",
        ]
        if int(values["fixed_opponents_delay_timesteps"]):
            delay = values["fixed_opponents_delay_timesteps"]
            lines.append(f"        fixed_opponents_delay_timesteps: {delay}")
    if values["learning_rate_final"] is not None:
        lines += [
            f"        learning_rate_final: !!float {values['learning_rate_final']:g}",
            f"        learning_rate_timesteps: {values['learning_rate_timesteps']}",
        ]
    return lines


def zoo_config_text(algo: str) -> str:
    """The text of the rl-zoo3 file for ``algo`` (``zoo_configs/ppo.yml`` or ``ppo_lstm.yml``)."""
    zoo_algo = ZOO_ALGOS[algo]
    what = "MLP policies, PPO" if algo == "ppo" else "LSTM policies, sb3-contrib RecurrentPPO"
    parts = [_ZOO_HEADER.format(what=what, zoo_algo=zoo_algo, file=f"{zoo_algo}.yml")]
    for env_id in ENV_IDS:
        parts.append("\n".join(_zoo_entry(env_id, algo, preset(env_id, algo))) + "\n")
    return "\n".join(parts)


def write_zoo_configs(directory: str | Path) -> list[Path]:
    """Write ``ppo.yml`` and ``ppo_lstm.yml`` for rl-zoo3 into ``directory``.

    :param directory: the target folder (created if missing)
    :return: the written files
    """
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for algo in ALGOS:
        path = folder / f"{ZOO_ALGOS[algo]}.yml"
        path.write_text(zoo_config_text(algo))
        written.append(path)
    return written


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m sb3_selfplay.presets DIRECTORY  (writes the rl-zoo3 files)")
    for written_path in write_zoo_configs(sys.argv[1]):
        print(f"wrote {written_path}")
