"""Snapshots loaded without their torch policy (issue: cheap cache misses).

For the kinds ``numpy_policy.actor_spec`` covers, ``load_snapshot`` checks the file's tensors
against the declared architecture and makes the numpy actor straight from them; the torch
policy is built on the first access of ``Snapshot.policy``. These tests check that the declared
architecture is SB3's (keys, shapes, order), that the direct actor is the one ``extract_actor``
makes from the torch policy (bit for bit), that nothing builds a torch policy until asked, that
bad files are refused at load with the torch build's messages, and that the byte-bounded cache
holds many such entries."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.policies import ActorCriticPolicy

import sb3_selfplay.snapshot_format as format_module
from sb3_selfplay.codecs import policy_class_name, policy_kwargs_to_json
from sb3_selfplay.numpy_policy import actor_spec, extract_actor, state_shapes
from sb3_selfplay.opponents import ENTRY_OVERHEAD_BYTES, FrozenPolicy, OpponentCache
from sb3_selfplay.policies import ReLUEmbedding, lstm_policy_kwargs, mlp_policy_kwargs
from sb3_selfplay.sampling import shared_cache
from sb3_selfplay.store import SnapshotError, SnapshotStore, load_snapshot

OBS = spaces.Box(-np.inf, np.inf, shape=(7,), dtype=np.float32)
ACT = spaces.Box(np.array([-0.5, -1.0, -0.2], np.float32), np.array([0.5, 0.3, 1.0], np.float32))

EMBED = dict(features_extractor_class=ReLUEmbedding, features_extractor_kwargs=dict(features_dim=6))
#: (class, kwargs) the direct build covers: the paper's two, and variations of each part
COVERED = {
    "mlp-paper": (ActorCriticPolicy, mlp_policy_kwargs(8)),
    "lstm-paper": (RecurrentActorCriticPolicy, lstm_policy_kwargs(8)),
    "mlp-default": (ActorCriticPolicy, {}),
    "mlp-list-relu": (ActorCriticPolicy, dict(net_arch=[5, 4], activation_fn=torch.nn.ReLU)),
    "mlp-empty-pi": (ActorCriticPolicy, dict(net_arch=dict(pi=[], vf=[3]))),
    "mlp-identity": (ActorCriticPolicy, dict(net_arch=[4], activation_fn=torch.nn.Identity)),
    "mlp-leaky": (ActorCriticPolicy, dict(net_arch=[4], activation_fn=torch.nn.LeakyReLU)),
    "mlp-elu": (ActorCriticPolicy, dict(net_arch=[4, 3], activation_fn=torch.nn.ELU)),
    "mlp-silu": (ActorCriticPolicy, dict(net_arch=[4], activation_fn=torch.nn.SiLU)),
    "mlp-sigmoid": (ActorCriticPolicy, dict(net_arch=[4], activation_fn=torch.nn.Sigmoid)),
    "mlp-embed": (ActorCriticPolicy, dict(EMBED, share_features_extractor=False, net_arch=[4])),
    "mlp-embed-shared": (ActorCriticPolicy, dict(EMBED, net_arch=[4])),
    "mlp-unshared-flatten": (ActorCriticPolicy, dict(share_features_extractor=False)),
    "lstm-flatten": (RecurrentActorCriticPolicy, dict(lstm_hidden_size=5, net_arch=[4])),
    "lstm-no-critic-lstm": (
        RecurrentActorCriticPolicy,
        dict(lstm_policy_kwargs(6), enable_critic_lstm=False, net_arch=dict(pi=[3], vf=[])),
    ),
    "lstm-embed-shared": (
        RecurrentActorCriticPolicy,
        dict(EMBED, lstm_hidden_size=5, net_arch=dict(pi=[4], vf=[3]), activation_fn=torch.nn.ReLU),
    ),
}
#: kinds left to the torch build
NOT_COVERED = {
    "sde": (ActorCriticPolicy, dict(use_sde=True)),
    "gelu": (ActorCriticPolicy, dict(activation_fn=torch.nn.GELU)),
    "two-lstm-layers": (RecurrentActorCriticPolicy, dict(lstm_hidden_size=4, n_lstm_layers=2)),
    "shared-lstm": (
        RecurrentActorCriticPolicy,
        dict(lstm_hidden_size=4, shared_lstm=True, enable_critic_lstm=False),
    ),
    "lstm-kwargs": (
        RecurrentActorCriticPolicy,
        dict(lstm_hidden_size=4, lstm_kwargs={"bias": False}),
    ),
}


def _policy(cls, kwargs, seed: int = 0, obs=OBS, act=ACT) -> ActorCriticPolicy:
    torch.manual_seed(seed)
    policy = cls(obs, act, lambda _: 0.0, **kwargs)
    with torch.no_grad():  # every parameter away from its init, actions large (some clipped)
        generator = torch.Generator().manual_seed(seed)
        for parameter in policy.parameters():
            parameter.add_(0.3 * torch.randn(parameter.shape, generator=generator))
        policy.action_net.weight.mul_(4.0)
    policy.set_training_mode(False)
    return policy


def _spec(policy: ActorCriticPolicy):
    return actor_spec(
        policy_class_name(policy),
        policy_kwargs_to_json(policy),
        policy.observation_space,
        policy.action_space,
    )


class _Stats:
    def __init__(self, shape, seed: int = 1) -> None:
        rng = np.random.default_rng(seed)
        self.mean = rng.normal(0.0, 2.0, shape)
        self.var = rng.uniform(0.1, 5.0, shape)
        self.count = 99.0


def _save(policy, root: Path, stats: bool = True, name: str = "main") -> Path:
    obs_rms = _Stats(policy.observation_space.shape) if stats else None
    return SnapshotStore(root).save(policy, timestep=3, obs_rms=obs_rms, name=name).path


def _rewrite(src: Path, dst: Path, edit) -> Path:
    """Copy a snapshot, letting ``edit`` change its tensors (a dict) in place."""
    tensors = load_file(str(src))
    with safe_open(str(src), framework="pt") as handle:
        metadata = dict(handle.metadata())
    edit(tensors)
    dst.parent.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(dst), metadata=metadata)
    return dst


def _layers(actor) -> list[np.ndarray]:
    """Every array of a numpy actor, in order (activations by name)."""
    out: list = [actor.log_std, actor.std, *(actor.lstm or ())]
    for layer in (*actor.layers, *actor.head):
        out += list(layer) if isinstance(layer, tuple) else [getattr(layer, "__name__", "f")]
    return out


def _assert_same_actor(a, b) -> None:
    left, right = _layers(a), _layers(b)
    assert len(left) == len(right)
    for x, y in zip(left, right, strict=True):
        if isinstance(x, str):
            assert x == y
        else:
            assert x.dtype == y.dtype == np.float32 and x.shape == y.shape
            np.testing.assert_array_equal(x, y)


@pytest.fixture()
def constructions(monkeypatch) -> list[str]:
    """Names of the policy classes constructed from now on (clear it after making the test's
    own policies)."""
    built: list[str] = []
    for cls in (ActorCriticPolicy, RecurrentActorCriticPolicy):
        original = cls.__init__

        def counting(self, *args, _cls=cls, _original=original, **kwargs):
            if type(self) is _cls:  # not the base class's __init__ under a subclass's
                built.append(_cls.__name__)
            _original(self, *args, **kwargs)

        monkeypatch.setattr(cls, "__init__", counting)
    return built


def _eager(monkeypatch) -> None:
    """Make load_snapshot build every policy with torch, as before the direct build."""
    monkeypatch.setattr(format_module, "actor_spec", lambda *args: None)


# ---- the declared architecture is SB3's -----------------------------------------------------


@pytest.mark.parametrize("kind", sorted(COVERED))
def test_state_shapes_are_sb3s(kind):
    cls, kwargs = COVERED[kind]
    for obs in (OBS, spaces.Box(-1.0, 1.0, shape=(2, 3), dtype=np.float64)):
        policy = cls(obs, ACT, lambda _: 0.0, **kwargs)
        spec = _spec(policy)
        assert spec is not None, kind
        expected = [(key, tuple(value.shape)) for key, value in policy.state_dict().items()]
        assert list(state_shapes(spec).items()) == expected  # keys, shapes and order


@pytest.mark.parametrize("kind", sorted(NOT_COVERED))
def test_other_kinds_are_left_to_torch(kind, tmp_path, constructions):
    cls, kwargs = NOT_COVERED[kind]
    policy = _policy(cls, kwargs)
    assert _spec(policy) is None
    path = _save(policy, tmp_path)
    constructions.clear()
    snapshot = load_snapshot(path)
    assert snapshot.policy_built and len(constructions) == 1  # built at load, as before
    for key, value in policy.state_dict().items():
        torch.testing.assert_close(snapshot.policy.state_dict()[key], value, rtol=0, atol=0)


def test_odd_recorded_values_are_left_to_torch():
    """Values SB3's constructor might take differently (or refuse) are not covered: the torch
    build decides, with its own messages."""
    kwargs = policy_kwargs_to_json(_policy(ActorCriticPolicy, dict(net_arch=[4])))
    assert actor_spec("ActorCriticPolicy", kwargs, OBS, ACT) is not None
    for key, value in (
        ("log_std_init", "0"),
        ("share_features_extractor", 1),
        ("features_extractor_kwargs", {"features_dim": 3}),  # FlattenExtractor takes none
        ("use_sde", None),
        ("squash_output", True),
        ("normalize_images", "yes"),
    ):
        assert actor_spec("ActorCriticPolicy", {**kwargs, key: value}, OBS, ACT) is None, key
    assert actor_spec("ActorCriticPolicy", kwargs, OBS, spaces.Discrete(3)) is None
    images = spaces.Box(0, 255, shape=(4,), dtype=np.uint8)
    assert actor_spec("ActorCriticPolicy", kwargs, images, ACT) is None
    assert actor_spec("ActorCriticPolicy", {**kwargs, "normalize_images": False}, images, ACT)


# ---- the direct actor is extract_actor's, the lazy policy is the eager one -------------------


@pytest.mark.parametrize("kind", sorted(COVERED))
def test_direct_actor_is_extract_actors_and_lazy_policy_is_the_saved_one(
    kind, tmp_path, constructions
):
    cls, kwargs = COVERED[kind]
    policy = _policy(cls, kwargs)
    path = _save(policy, tmp_path)
    constructions.clear()
    snapshot = load_snapshot(path)
    assert constructions == [] and not snapshot.policy_built
    actor = snapshot.actor
    assert actor is not None and actor.recurrent == (cls is RecurrentActorCriticPolicy)
    assert FrozenPolicy(snapshot).lean and not snapshot.policy_built
    loaded = snapshot.policy  # the lazy build
    assert snapshot.policy_built and constructions == [cls.__name__]
    assert snapshot.policy is loaded and len(constructions) == 1  # built once
    assert type(loaded) is cls and not loaded.training
    assert not any(p.requires_grad for p in loaded.parameters())
    assert set(loaded.state_dict()) == set(policy.state_dict())
    for key, value in policy.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[key], value, rtol=0, atol=0)
    _assert_same_actor(actor, extract_actor(loaded))
    _assert_same_actor(actor, extract_actor(policy))


@pytest.mark.parametrize("dtype", [torch.float64, torch.float16, torch.bfloat16])
@pytest.mark.parametrize("kind", ["mlp-paper", "lstm-paper", "mlp-embed"])
def test_other_float_dtypes_round_as_load_state_dict_does(kind, dtype, tmp_path, monkeypatch):
    cls, kwargs = COVERED[kind]
    src = _save(_policy(cls, kwargs), tmp_path / "src")

    def cast(tensors):
        for key in tensors:
            if key.startswith("policy."):
                tensors[key] = (tensors[key] * 1.001).to(dtype)

    path = _rewrite(src, tmp_path / "cast" / "v00000001.safetensors", cast)
    direct = load_snapshot(path)
    _eager(monkeypatch)
    eager = load_snapshot(path)
    _assert_same_actor(direct.actor, eager.actor)
    for key, value in eager.policy.state_dict().items():
        torch.testing.assert_close(direct.policy.state_dict()[key], value, rtol=0, atol=0)


@pytest.mark.parametrize("kind", ["mlp-embed", "mlp-embed-shared", "lstm-embed-shared"])
def test_aliased_embedding_tensors_resolve_as_load_state_dict_does(kind, tmp_path, monkeypatch):
    """The embedding is one module under several state-dict names; a file may give them
    different (finite) values, and the one ``load_state_dict`` copies last wins."""
    cls, kwargs = COVERED[kind]
    src = _save(_policy(cls, kwargs), tmp_path / "src")

    def differ(tensors):
        for index, alias in enumerate(("features", "pi_features", "vf_features")):
            key = f"policy.{alias}_extractor.linear.bias"
            tensors[key] = torch.full_like(tensors[key], 0.1 * (index + 1))

    path = _rewrite(src, tmp_path / "alias" / "v00000001.safetensors", differ)
    direct = load_snapshot(path)
    _eager(monkeypatch)
    eager = load_snapshot(path)
    _assert_same_actor(direct.actor, eager.actor)
    for key, value in eager.policy.state_dict().items():
        torch.testing.assert_close(direct.policy.state_dict()[key], value, rtol=0, atol=0)


# ---- nothing builds a torch policy until asked -----------------------------------------------


@pytest.mark.parametrize("kind", ["mlp-paper", "lstm-paper"])
def test_cache_and_frozen_policy_never_build_the_torch_policy(kind, tmp_path, constructions):
    cls, kwargs = COVERED[kind]
    path = _save(_policy(cls, kwargs), tmp_path)
    constructions.clear()
    cache = OpponentCache()
    for deterministic in (True, False):
        opponent = cache.get(path, deterministic=deterministic)
        assert opponent.lean
        opponent.reset()
        for _ in range(5):
            opponent.act(np.ones(OBS.shape, np.float32))
    assert constructions == [] and not cache.snapshot(path).policy_built
    assert opponent.policy is cache.snapshot(path).policy  # FrozenPolicy.policy builds it
    assert constructions == [cls.__name__]


def test_lazy_build_leaves_the_global_torch_rng_alone(tmp_path):
    path = _save(_policy(*COVERED["lstm-paper"]), tmp_path)
    state = torch.get_rng_state()
    snapshot = load_snapshot(path)
    assert not snapshot.policy_built
    assert snapshot.policy is not None and snapshot.policy_built
    assert torch.equal(state, torch.get_rng_state())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_a_loaded_snapshot_does_not_keep_its_file_mapped(tmp_path):
    """safetensors' tensors map the file: an entry keeps copies, not the mapping (which would
    cost the whole file in memory, and break if the file were truncated)."""
    path = _save(_policy(*COVERED["lstm-paper"]), tmp_path)
    snapshot = OpponentCache().snapshot(path)
    FrozenPolicy(snapshot).act(np.zeros(OBS.shape, np.float32))
    with open("/proc/self/maps") as maps:
        assert str(path) not in maps.read()
    assert snapshot.actor is not None and not snapshot.policy_built


# ---- bad files are refused at load, with the torch build's messages -------------------------


def _bad_files(src: Path, folder: Path, labels: tuple[str, ...] = ()) -> dict[str, Path]:
    """Copies of ``src`` with their policy tensors broken, one per label (all by default)."""

    def edit(fn):
        def run(tensors):
            fn(tensors)

        return run

    def grow(key, dim):
        def change(tensors):
            shape = list(tensors[key].shape)
            shape[dim] += 1
            tensors[key] = torch.zeros(shape, dtype=tensors[key].dtype)

        return change

    def both(*edits):
        def change(tensors):
            for fn in edits:
                fn(tensors)

        return change

    cases = {
        "wide-action-net": grow("policy.action_net.weight", 1),
        "long-log-std": grow("policy.log_std", 0),
        "wide-critic-lstm": grow("policy.lstm_critic.weight_ih_l0", 1),
        "two-shapes": both(
            grow("policy.value_net.weight", 0), grow("policy.pi_features_extractor.linear.bias", 0)
        ),
        "no-action-net": lambda t: t.pop("policy.action_net.weight"),
        "no-critic-bias": lambda t: t.pop("policy.lstm_critic.bias_hh_l0"),
        "extra-tensor": lambda t: t.update({"policy.extra.weight": torch.zeros(2)}),
        "missing-and-extra": both(
            lambda t: t.pop("policy.value_net.bias"),
            lambda t: t.update({"policy.value_net.bias2": torch.zeros(1)}),
        ),
    }
    return {
        label: _rewrite(src, folder / label / "v00000001.safetensors", edit(fn))
        for label, fn in cases.items()
        if not labels or label in labels
    }


def test_bad_tensors_are_refused_at_load_naming_the_file(tmp_path, monkeypatch, constructions):
    src = _save(_policy(*COVERED["lstm-paper"]), tmp_path / "src")
    files = _bad_files(src, tmp_path / "bad")
    constructions.clear()
    direct = {}
    for label, path in files.items():
        with pytest.raises(SnapshotError, match="policy tensors do not fit") as excinfo:
            load_snapshot(path)
        message = str(excinfo.value)
        assert str(path) in message and "\n" not in message, label
        direct[label] = message
    assert constructions == []  # refused from the declared shapes, nothing built
    assert "size mismatch for action_net.weight" in direct["wide-action-net"]
    assert "missing ['action_net.weight']" in direct["no-action-net"]
    assert "unexpected ['extra.weight']" in direct["extra-tensor"]
    _eager(monkeypatch)
    for label, path in files.items():
        with pytest.raises(SnapshotError) as excinfo:
            load_snapshot(path)
        assert str(excinfo.value) == direct[label], label  # the message the torch build gives


def test_an_mlp_file_with_a_wrong_shape_is_refused_in_the_cache(tmp_path):
    src = _save(_policy(*COVERED["mlp-paper"]), tmp_path / "src")
    bad = _bad_files(src, tmp_path / "bad", ("wide-action-net",))["wide-action-net"]
    with pytest.raises(SnapshotError, match=rf"{bad}.*size mismatch for action_net\.weight"):
        OpponentCache().get(bad)


# ---- the byte-bounded cache -------------------------------------------------------------------


def _many(tmp_path: Path, n: int, kind: str = "mlp-paper") -> list[Path]:
    policy = _policy(*COVERED[kind])
    store = SnapshotStore(tmp_path)
    return [store.save(policy, timestep=i, obs_rms=_Stats(OBS.shape)).path for i in range(n)]


def test_cache_holds_many_lean_entries(tmp_path, counting_loads):
    paths = _many(tmp_path, 40)
    cache = OpponentCache()  # the default: bounded by bytes only
    assert cache.max_size is None and cache.max_bytes == 128 * 2**20
    for path in paths:
        cache.get(path).act(np.zeros(OBS.shape, np.float32))
    for path in paths:
        cache.get(path)
    assert len(cache) == 40 and len(counting_loads) == 40 and cache.hits == 40
    entry = load_snapshot(paths[0]).nbytes + ENTRY_OVERHEAD_BYTES
    assert cache.nbytes == 40 * entry
    assert not any(cache.snapshot(path).policy_built for path in paths)


def test_cache_evicts_by_bytes_least_recently_used_first(tmp_path, counting_loads):
    paths = _many(tmp_path, 12)
    entry = load_snapshot(paths[0]).nbytes + ENTRY_OVERHEAD_BYTES
    cache = OpponentCache(max_bytes=5 * entry + entry // 2)
    for path in paths[:5]:
        cache.get(path)
    assert len(cache) == 5 and cache.nbytes == 5 * entry
    cache.get(paths[0])  # refreshed: paths[1] is now the oldest
    cache.get(paths[5])  # a sixth does not fit: paths[1] goes
    assert len(cache) == 5 and cache.nbytes <= cache.max_bytes
    loads = len(counting_loads)
    cache.get(paths[0])
    assert len(counting_loads) == loads
    cache.get(paths[1])
    assert len(counting_loads) == loads + 1
    for path in paths:
        cache.get(path)
    assert len(cache) == 5 and cache.nbytes == 5 * entry


def test_a_built_torch_policy_counts_and_evicts(tmp_path):
    paths = _many(tmp_path, 6)
    lean = load_snapshot(paths[0])
    entry = lean.nbytes + ENTRY_OVERHEAD_BYTES
    assert lean.policy is not None
    built = lean.nbytes + ENTRY_OVERHEAD_BYTES
    assert built > entry
    cache = OpponentCache(max_bytes=4 * entry + entry // 2)
    for path in paths[:4]:
        cache.get(path)
    assert len(cache) == 4
    assert cache.get(paths[3]).policy is not None  # asked for: the entry grows
    cache.get(paths[3])
    assert cache.nbytes == 3 * entry + built
    cache.get(paths[4])  # the oldest lean entries make room for it and the built one
    kept, total = 5, 4 * entry + built
    while total > cache.max_bytes:
        kept, total = kept - 1, total - entry
    assert kept < 5 and len(cache) == kept and cache.nbytes == total
    assert cache.snapshot(paths[3]).policy_built  # the built entry was used more recently


def test_an_entry_bigger_than_the_budget_is_still_served(tmp_path, counting_loads):
    paths = _many(tmp_path, 3, kind="lstm-paper")
    cache = OpponentCache(max_bytes=1)
    for path in paths:
        opponent = cache.get(path)
        assert opponent.act(np.zeros(OBS.shape, np.float32)).shape == ACT.shape
        assert len(cache) == 1  # kept alone
    cache.get(paths[-1])
    assert len(counting_loads) == 3 and cache.hits == 1


def test_cache_bounds_are_validated_and_max_size_still_counts(tmp_path):
    for bad in (dict(max_size=0), dict(max_bytes=0), dict(max_size=None, max_bytes=None)):
        with pytest.raises(ValueError, match="max_size|max_bytes"):
            OpponentCache(**bad)
    paths = _many(tmp_path, 4)
    cache = OpponentCache(2)  # a count, as callers passed it before
    for path in paths:
        cache.get(path)
    assert len(cache) == 2


def test_rewritten_file_is_reloaded(tmp_path, counting_loads):
    path = _many(tmp_path, 1)[0]
    cache = OpponentCache()
    first = cache.get(path)
    other = _policy(*COVERED["mlp-paper"], seed=5)
    tmp = tmp_path / "other"
    replacement = SnapshotStore(tmp).save(other, timestep=0, obs_rms=_Stats(OBS.shape)).path
    os.replace(replacement, path)
    second = cache.get(path)
    assert len(counting_loads) == 2 and first.snapshot is not second.snapshot
    obs = np.ones(OBS.shape, np.float32)
    expected = FrozenPolicy(load_snapshot(path), deterministic=True).act(obs)
    np.testing.assert_array_equal(cache.get(path, deterministic=True).act(obs), expected)


def test_shared_cache_is_bounded_by_bytes_unless_every_owner_counts():
    class Owner:
        pass

    obs = spaces.Box(-1.0, 1.0, shape=(11,), dtype=np.float32)
    owners = [Owner(), Owner()]
    cache = shared_cache(owners[0], 3, obs, ACT)
    assert cache.max_size == 3
    assert shared_cache(owners[1], 4, obs, ACT) is cache and cache.max_size == 7
    default = Owner()
    assert shared_cache(default, None, obs, ACT) is cache
    assert cache.max_size is None and cache.max_bytes == 128 * 2**20
    del default
    import gc

    gc.collect()
    assert shared_cache(owners[0], 3, obs, ACT).max_size == 7


def test_snapshot_metadata_is_unchanged_by_the_direct_build(tmp_path):
    """The header a direct load reports is the header read_info reports."""
    path = _save(_policy(*COVERED["lstm-paper"]), tmp_path)
    snapshot = load_snapshot(path)
    assert snapshot.info == format_module.read_info(path)
    with safe_open(str(path), framework="pt") as handle:
        record = json.loads(handle.metadata()["snapshot"])
    assert snapshot.info.policy_kwargs == record["policy_kwargs"]


@pytest.mark.parametrize("kind", ["mlp-leaky", "lstm-paper"])
def test_a_snapshot_loaded_without_its_policy_pickles(kind, tmp_path, constructions):
    """As a snapshot with its torch policy did (e.g. an opponent sent to a worker process)."""
    import copy
    import pickle

    path = _save(_policy(*COVERED[kind]), tmp_path)
    constructions.clear()
    snapshot = load_snapshot(path)
    obs = np.linspace(-1.0, 1.0, OBS.shape[0], dtype=np.float32)
    expected = FrozenPolicy(snapshot, deterministic=True).act(obs)
    for clone in (pickle.loads(pickle.dumps(snapshot)), copy.deepcopy(snapshot)):
        assert not clone.policy_built and clone.info == snapshot.info
        np.testing.assert_array_equal(FrozenPolicy(clone, deterministic=True).act(obs), expected)
        for key, value in snapshot.policy.state_dict().items():
            torch.testing.assert_close(clone.policy.state_dict()[key], value, rtol=0, atol=0)
    assert constructions == [COVERED[kind][0].__name__] * 3
