"""``ThreadVecEnv``: a ``DummyVecEnv`` stepped in threads gives the ``DummyVecEnv``'s results."""

from __future__ import annotations

import threading

import gymnasium
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv
from tiny_run import ROLLOUT, TINY

import sb3_selfplay  # noqa: F401  (registers the env ids)
from sb3_selfplay.opponents import OpponentCache
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.trainer import STORE, SelfPlayTrainer, TrainerError
from sb3_selfplay.vec import ThreadVecEnv

# short episodes, so that the steps below cross several resets in every env
ENV_KWARGS = {"opponent": "random", "max_steps": 25}


def _vec(cls, n_envs: int = 5, **kwargs):
    return make_vec_env(
        "sb3_selfplay/SumoAnts-v0",
        n_envs=n_envs,
        seed=3,
        vec_env_cls=cls,
        env_kwargs=ENV_KWARGS,
        vec_env_kwargs=kwargs or None,
    )


def test_it_steps_as_a_dummy_vec_env_does():
    dummy, threaded = _vec(DummyVecEnv), _vec(ThreadVecEnv, threads=2)
    assert threaded.threads == 2
    np.testing.assert_array_equal(dummy.reset(), threaded.reset())
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(60):
        actions = rng.uniform(-1, 1, size=(5, *dummy.action_space.shape)).astype(np.float32)
        expected, got = dummy.step(actions), threaded.step(actions)
        for a, b in zip(expected[:3], got[:3], strict=True):
            np.testing.assert_array_equal(a, b)
        for info_a, info_b in zip(expected[3], got[3], strict=True):
            assert info_a.keys() == info_b.keys()
            if "terminal_observation" in info_a:
                resets += 1
                np.testing.assert_array_equal(
                    info_a["terminal_observation"], info_b["terminal_observation"]
                )
            assert info_a["reward_dense"] == info_b["reward_dense"]
    assert resets >= 10  # every env ended episodes inside the threads
    dummy.close()
    threaded.close()


def test_an_env_that_raises_raises_in_the_caller():
    class Failing(gymnasium.Wrapper):
        def step(self, action):
            raise RuntimeError("the physics blew up")

    def failing():
        return Failing(gymnasium.make("sb3_selfplay/SumoAnts-v0", **ENV_KWARGS))

    venv = ThreadVecEnv([failing, failing], threads=2)
    venv.reset()
    with pytest.raises(RuntimeError, match="the physics blew up"):
        venv.step(np.zeros((2, *venv.action_space.shape), dtype=np.float32))
    venv.close()


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_a_bad_thread_count_is_refused(bad):
    with pytest.raises(ValueError, match="threads must be an integer >= 1"):
        _vec(ThreadVecEnv, n_envs=1, threads=bad)


def test_no_more_threads_than_envs():
    venv = _vec(ThreadVecEnv, n_envs=2, threads=8)
    assert venv.threads == 2
    venv.close()


def test_the_trainer_takes_it_and_names_the_choices_otherwise(tmp_path):
    with SelfPlayTrainer(
        "SumoHumans-v0", tmp_path / "run", hyperparams={**TINY, "vec_env": "thread"}
    ) as trainer:
        assert isinstance(trainer.members[0].venv.venv, ThreadVecEnv)
        trainer.learn(2 * ROLLOUT)  # the second rollout draws the first's snapshots
    store = SnapshotStore(tmp_path / "run" / STORE)
    assert store.latest_version(store.names()[0]) >= 1
    with pytest.raises(TrainerError, match="vec_env must be one of 'dummy', 'thread', 'subproc'"):
        SelfPlayTrainer("SumoHumans-v0", tmp_path / "bad", hyperparams={"vec_env": "threads"})


def test_the_opponent_cache_serves_threads_one_load_per_file(tmp_path):
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", hyperparams=TINY) as trainer:
        trainer.learn(3 * ROLLOUT)
    store = SnapshotStore(tmp_path / "run" / STORE)
    (name,) = store.names()
    paths = [store.path(name, v) for v in store.versions(name)]
    assert len(paths) >= 3
    cache = OpponentCache(max_size=len(paths))
    start, errors = threading.Barrier(4), []

    def draw(offset: int) -> None:
        start.wait()
        try:
            for i in range(40):
                cache.get(paths[(i + offset) % len(paths)])
        except Exception as exc:  # noqa: BLE001  (reported below)
            errors.append(exc)

    threads = [threading.Thread(target=draw, args=(k,)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert cache.loads == len(paths) and cache.hits == 4 * 40 - len(paths)
    assert len(cache) == len(paths)
