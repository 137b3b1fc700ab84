"""Real short self-play training runs (PPO and RecurrentPPO, SubprocVecEnv with 2 envs)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

import sb3_selfplay  # noqa: F401
from sb3_selfplay.callbacks import SelfPlayCallback, linear_schedule_value
from sb3_selfplay.opponents import make_opponent
from sb3_selfplay.policies import lstm_policy_kwargs, mlp_policy_kwargs
from sb3_selfplay.store import SnapshotStore

N_ENVS, N_STEPS, ROLLOUTS = 2, 64, 8
TOTAL = N_ENVS * N_STEPS * ROLLOUTS
ANNEAL = TOTAL // 2
_VERSION = re.compile(r"/v(\d+)$")


class Recorder(BaseCallback):
    """Records, for every step, the timestep, alpha, opponent and the store's newest version."""

    def __init__(self, store: SnapshotStore) -> None:
        super().__init__()
        self.store = store
        self.rows: list[tuple[int, float, str, int]] = []

    def _on_step(self) -> bool:
        newest = self.store.latest_version() or 0
        for info in self.locals["infos"]:
            self.rows.append((self.num_timesteps, info["alpha"], info["opponent"], newest))
        return True


def _train(algo: str, tmp_path: Path, delta: float):
    snapshot_dir = tmp_path / f"{algo}-{delta}"
    # "module:id" makes gymnasium import sb3_selfplay inside the subprocesses too
    venv = make_vec_env(
        "sb3_selfplay:sb3_selfplay/SumoAnts-v0",
        n_envs=N_ENVS,
        vec_env_cls=SubprocVecEnv,
        env_kwargs={"delta": delta, "max_steps": 16},
        seed=0,
    )
    venv = VecNormalize(venv)
    if algo == "ppo":
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=N_STEPS,
            batch_size=64,
            n_epochs=1,
            policy_kwargs=mlp_policy_kwargs(),
            seed=0,
        )
    else:
        model = RecurrentPPO(
            "MlpLstmPolicy",
            venv,
            n_steps=N_STEPS,
            batch_size=64,
            n_epochs=1,
            policy_kwargs=lstm_policy_kwargs(),
            seed=0,
        )
    selfplay = SelfPlayCallback(str(snapshot_dir), anneal_timesteps=ANNEAL, delta=delta)
    recorder = Recorder(SnapshotStore(snapshot_dir))
    model.learn(TOTAL, callback=CallbackList([selfplay, recorder]))
    return model, venv, selfplay, recorder


@pytest.fixture(scope="module", params=["ppo", "recurrent"])
def run_delta0(request, tmp_path_factory):
    model, venv, selfplay, recorder = _train(request.param, tmp_path_factory.mktemp("d0"), 0.0)
    yield request.param, model, venv, selfplay, recorder
    venv.close()


def test_snapshots_appear_with_rising_versions(run_delta0):
    _, _, _, selfplay, _ = run_delta0
    versions = selfplay.snapshots.store.versions()
    # initial policy + one per rollout after the first
    assert versions == list(range(1, ROLLOUTS + 1))
    timesteps = [selfplay.snapshots.store.info(("main", v)).timestep for v in versions]
    assert timesteps == sorted(timesteps) and timesteps[0] == 0 and timesteps[-1] > 0


def test_delta0_plays_more_than_one_version(run_delta0):
    _, _, _, _, recorder = run_delta0
    versions = {int(m.group(1)) for _, _, opp, _ in recorder.rows if (m := _VERSION.search(opp))}
    assert len(versions) >= 3, versions
    # old versions keep being drawn once newer ones exist
    late = {
        int(m.group(1))
        for t, _, opp, newest in recorder.rows
        if newest >= 5 and (m := _VERSION.search(opp))
    }
    assert min(late) < 4, late


def test_alpha_in_info_falls_as_scheduled(run_delta0):
    _, _, _, _, recorder = run_delta0
    alphas = np.array([a for _, a, _, _ in recorder.rows])
    assert alphas[0] == 1.0 and alphas[-1] == 0.0
    assert np.all(np.diff(alphas) <= 1e-12)  # never rises
    for timestep, alpha, _, _ in recorder.rows:
        # alpha is set at each rollout start: it lags the schedule by at most one rollout
        rollout_start = ((timestep - 1) // (N_ENVS * N_STEPS)) * N_ENVS * N_STEPS
        assert alpha == pytest.approx(linear_schedule_value(1.0, 0.0, ANNEAL, rollout_start))


def test_reloaded_snapshot_acts_like_its_policy(run_delta0, tmp_path):
    algo, model, venv, _, _ = run_delta0
    store = SnapshotStore(tmp_path / "eval")
    info = store.save_model(model, vec_normalize=venv)
    space = venv.observation_space
    opponent = make_opponent(str(info.path), space, venv.action_space, deterministic=True)
    opponent.reset()
    rng = np.random.default_rng(0)
    state, start = None, np.ones((1,), dtype=bool)
    for _ in range(6):
        raw = rng.normal(size=space.shape) * 3
        expected, state = model.predict(
            venv.normalize_obs(raw)[None], state=state, episode_start=start, deterministic=True
        )
        start = np.zeros((1,), dtype=bool)
        np.testing.assert_allclose(opponent.act(raw), expected[0], rtol=1e-5, atol=1e-6)


def test_delta1_plays_only_the_newest(tmp_path):
    _, venv, _, recorder = _train("ppo", tmp_path, 1.0)
    venv.close()
    seen = 0
    for _, _, opponent, newest in recorder.rows:
        match = _VERSION.search(opponent)
        if match:
            seen += 1
            # drawn at the episode's reset: the newest then, or one behind if a snapshot was
            # saved during the (16-step) episode
            assert int(match.group(1)) >= newest - 1
    assert seen > 0
