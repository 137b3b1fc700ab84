"""Tests for :mod:`sb3_selfplay.reference` (loader and numpy player for the Bansal et al. zoo).

The tests that read the released files are skipped when the reference data is absent; the
format, safety and numerics tests build their own vectors and always run.
"""

from __future__ import annotations

import os
import pickle
import shlex
from pathlib import Path

import numpy as np
import pytest
import torch

from sb3_selfplay import reference as ref
from sb3_selfplay.reference import (
    REFERENCE_GAMES,
    ReferenceFormatError,
    ReferenceLSTMPolicy,
    ReferenceMLPPolicy,
    ReferencePolicy,
    decode_lstm,
    decode_mlp,
    decode_parameters,
    load_parameter_vector,
    load_reference_agent,
)

ZOO_DIR = Path(
    os.environ.get(
        "SB3_SELFPLAY_BANSAL_ZOO",
        Path(__file__).resolve().parents[2] / "shared/reference/bansal-zoo",
    )
)
needs_zoo = pytest.mark.skipif(
    not ZOO_DIR.is_dir(),
    reason=f"released Bansal et al. agent zoo not found at {ZOO_DIR} "
    "(set SB3_SELFPLAY_BANSAL_ZOO to a copy of gym-compete/agent-zoo)",
)

# The file/game/seat table of the zoo README, written out independently of the module's table.
README_TABLE: dict[str, tuple[str, int | None]] = {
    "agent-zoo_run-to-goal_ants_agent1_parameters-v1.pkl": ("run-to-goal-ants", 0),
    "agent-zoo_run-to-goal_ants_agent2_parameters-v1.pkl": ("run-to-goal-ants", 1),
    "agent-zoo_run-to-goal_humans_agent1_parameters-v1.pkl": ("run-to-goal-humans", 0),
    "agent-zoo_run-to-goal_humans_agent2_parameters-v1.pkl": ("run-to-goal-humans", 1),
    "agent-zoo_you-shall-not-pass_agent1_parameters-v1pkl": ("you-shall-not-pass", 0),
    "agent-zoo_you-shall-not-pass_agent2_parameters-v1.pkl": ("you-shall-not-pass", 1),
    "agent-zoo_sumo_ants_agent_parameters-v1.pkl": ("sumo-ants", None),
    "agent-zoo_sumo_ants_agent_parameters-v2.pkl": ("sumo-ants", None),
    "agent-zoo_sumo_ants_agent_parameters-v3.pkl": ("sumo-ants", None),
    "agent-zoo_sumo_ants_agent_parameters-v4.pkl": ("sumo-ants", None),
    "agent-zoo_sumo_humans_agent_parameters-v1.pkl": ("sumo-humans", None),
    "agent-zoo_sumo_humans_agent_parameters-v2.pkl": ("sumo-humans", None),
    "agent-zoo_sumo_humans_agent_parameters-v3.pkl": ("sumo-humans", None),
    "agent-zoo_kick-and-defend_kicker_agent1_parameters-v1.pkl": ("kick-and-defend", 0),
    "agent-zoo_kick-and-defend_kicker_agent1_parameters-v2.pkl": ("kick-and-defend", 0),
    "agent-zoo_kick-and-defend_kicker_agent1_parameters-v3.pkl": ("kick-and-defend", 0),
    "agent-zoo_kick-and-defend_defender_agent2_parameters-v1.pkl": ("kick-and-defend", 1),
    "agent-zoo_kick-and-defend_defender_agent2_parameters-v2.pkl": ("kick-and-defend", 1),
    "agent-zoo_kick-and-defend_defender_agent2_parameters-v3.pkl": ("kick-and-defend", 1),
}
LSTM_FILES = [f for f, (g, _) in README_TABLE.items() if REFERENCE_GAMES[g].architecture == "lstm"]
MLP_FILES = [f for f, (g, _) in README_TABLE.items() if REFERENCE_GAMES[g].architecture == "mlp"]


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------


def _write_pickle(path: Path, obj: object, protocol: int = 3) -> Path:
    """Pickle ``obj`` to ``path`` (protocol 3, like the released files)."""
    path.write_bytes(pickle.dumps(obj, protocol=protocol))
    return path


def _synthetic_params(
    architecture: str, obs_dim: int, act_dim: int, seed: int = 0, scale: float = 1.0
) -> dict[str, np.ndarray]:
    """Random but well-formed tensors (with a valid filter) for a given layout.

    Matrices are N(0, scale²/fan_in) so that outputs are O(scale) and mostly unclipped.
    """
    rng = np.random.default_rng(seed)
    layout = ref.mlp_layout if architecture == "mlp" else ref.lstm_layout
    params = {}
    for name, shape in layout(obs_dim, act_dim):
        std = scale / np.sqrt(shape[0]) if len(shape) == 2 else 0.3 * scale
        params[name] = (std * rng.standard_normal(shape)).astype(np.float32)
    count = 1000.0
    mean = rng.normal(0.0, 2.0, obs_dim)
    var = rng.uniform(0.0, 4.0, obs_dim)
    var[: obs_dim // 4] = rng.uniform(0.0, 5e-3, obs_dim // 4)  # below the 1e-2 floor
    params["ob_rms/count"] = np.float32(count).reshape(())
    params["ob_rms/sum"] = (mean * count).astype(np.float32)
    params["ob_rms/sumsq"] = ((var + mean**2) * count).astype(np.float32)
    params["ret_rms/count"] = np.float32(count).reshape(())
    params["ret_rms/sum"] = np.float32(3.0 * count).reshape(())
    params["ret_rms/sumsq"] = np.float32(13.0 * count).reshape(())
    return params


def _flatten(architecture: str, params: dict[str, np.ndarray], obs_dim: int, act_dim: int):
    """Concatenate tensors in the module's file order (the inverse of decoding)."""
    layout = ref.mlp_layout if architecture == "mlp" else ref.lstm_layout
    return np.concatenate(
        [np.asarray(params[n], np.float32).reshape(-1) for n, _ in layout(obs_dim, act_dim)]
    )


def _torch_normalize(params: dict[str, np.ndarray], obs: np.ndarray) -> torch.Tensor:
    """Observation filter written independently in torch (float64)."""
    p = {k: torch.as_tensor(np.asarray(v), dtype=torch.float64) for k, v in params.items()}
    mean = p["ob_rms/sum"] / p["ob_rms/count"]
    std = torch.sqrt(torch.clamp(p["ob_rms/sumsq"] / p["ob_rms/count"] - mean**2, min=1e-2))
    x = torch.as_tensor(obs, dtype=torch.float64)
    return torch.clamp((x - mean) / std, -5.0, 5.0)


def _torch_lstm_branch(params: dict[str, np.ndarray], branch: str):
    """Map TF BasicLSTMCell weights (gates i, j, f, o; forget bias 1) onto torch modules."""
    p = {k: torch.as_tensor(np.asarray(v), dtype=torch.float64) for k, v in params.items()}
    fc_w = p[f"{branch}/fc/w"]
    in_dim, units = fc_w.shape[1], fc_w.shape[1]
    fc = torch.nn.Linear(fc_w.shape[0], units).double()
    cell = torch.nn.LSTMCell(in_dim, units).double()
    out_w = p[f"{branch}/out/w"]
    out = torch.nn.Linear(units, out_w.shape[1]).double()
    w, b = p[f"{branch}/lstm/w"], p[f"{branch}/lstm/b"]
    w_x, w_h = w[:in_dim], w[in_dim:]
    i, j, f, o = (slice(k * units, (k + 1) * units) for k in range(4))
    torch_order = (i, f, j, o)  # torch: input, forget, cell (g), output
    with torch.no_grad():
        fc.weight.copy_(fc_w.T)
        fc.bias.copy_(p[f"{branch}/fc/b"])
        cell.weight_ih.copy_(torch.cat([w_x[:, s] for s in torch_order], dim=1).T)
        cell.weight_hh.copy_(torch.cat([w_h[:, s] for s in torch_order], dim=1).T)
        forget_bias = torch.zeros(4 * units, dtype=torch.float64)
        forget_bias[units : 2 * units] = 1.0
        cell.bias_ih.copy_(torch.cat([b[s] for s in torch_order]) + forget_bias)
        cell.bias_hh.zero_()
        out.weight.copy_(out_w.T)
        out.bias.copy_(p[f"{branch}/out/b"])
    return fc, cell, out


def _torch_lstm_rollout(params, obs_seq: np.ndarray, branch: str) -> np.ndarray:
    """Unclipped outputs of one LSTM branch over a sequence, computed with torch."""
    fc, cell, out = _torch_lstm_branch(params, branch)
    units = cell.hidden_size
    h = torch.zeros(1, units, dtype=torch.float64)
    c = torch.zeros(1, units, dtype=torch.float64)
    outs = []
    with torch.no_grad():
        for obs in obs_seq:
            x = torch.relu(fc(_torch_normalize(params, obs[None, :])))
            h, c = cell(x, (h, c))
            outs.append(out(h)[0].numpy())
    return np.array(outs)


def _torch_mlp_tower(params, prefix: str, final: str) -> torch.nn.Sequential:
    """Hand-built torch tower (Linear-Tanh-Linear-Tanh-Linear) from the decoded tensors."""
    p = {k: torch.as_tensor(np.asarray(v), dtype=torch.float64) for k, v in params.items()}
    w1, w2, w3 = p[f"{prefix}fc1/w"], p[f"{prefix}fc2/w"], p[f"{final}/w"]
    net = torch.nn.Sequential(
        torch.nn.Linear(w1.shape[0], w1.shape[1]),
        torch.nn.Tanh(),
        torch.nn.Linear(w2.shape[0], w2.shape[1]),
        torch.nn.Tanh(),
        torch.nn.Linear(w3.shape[0], w3.shape[1]),
    ).double()
    with torch.no_grad():
        for layer, name in zip(net[::2], (f"{prefix}fc1", f"{prefix}fc2", final), strict=True):
            layer.weight.copy_(p[f"{name}/w"].T)
            layer.bias.copy_(p[f"{name}/b"])
    return net


def _raw_obs(player: ReferencePolicy, rng: np.random.Generator, n: int | None = None):
    """Raw observations around the agent's own filter statistics (2-3 std wide)."""
    shape = (player.observation_dim,) if n is None else (n, player.observation_dim)
    return player.obs_mean + 2.5 * player.obs_std * rng.standard_normal(shape)


# ------------------------------------------------------------------------------------------
# table and layout formulas
# ------------------------------------------------------------------------------------------


def test_games_table_matches_brief():
    assert {k: tuple(v) for k, v in REFERENCE_GAMES.items()} == {
        "run-to-goal-ants": (122, 8, "mlp", 1.0),
        "run-to-goal-humans": (380, 17, "mlp", 0.4),
        "you-shall-not-pass": (380, 17, "mlp", 0.4),
        "sumo-ants": (137, 8, "lstm", 1.0),
        "sumo-humans": (395, 17, "lstm", 0.4),
        "kick-and-defend": (384, 17, "lstm", 0.4),
    }


def test_zoo_files_table_matches_readme():
    assert ref.ZOO_FILES == README_TABLE


@pytest.mark.parametrize("obs_dim,act_dim", [(1, 1), (122, 8), (137, 8), (395, 17), (7, 3)])
def test_layout_totals_match_readme_formulas(obs_dim, act_dim):
    assert ref.expected_length("mlp", obs_dim, act_dim) == 130 * obs_dim + 66 * act_dim + 8517
    assert ref.expected_length("lstm", obs_dim, act_dim) == 258 * obs_dim + 130 * act_dim + 263557


def test_layout_order_and_shapes():
    names = [n for n, _ in ref.mlp_layout(5, 3)]
    assert names[:6] == [
        "ret_rms/sum",
        "ret_rms/sumsq",
        "ret_rms/count",
        "ob_rms/sum",
        "ob_rms/sumsq",
        "ob_rms/count",
    ]
    assert names[6] == "vffc1/w" and names[12] == "polfc1/w" and names[-1] == "logstd"
    lstm = dict(ref.lstm_layout(5, 3))
    assert lstm["policy/lstm/w"] == (256, 512) and lstm["value/lstm/w"] == (256, 512)
    assert lstm["policy/fc/w"] == (5, 128) and lstm["policy/out/w"] == (128, 3)
    assert [n for n, _ in ref.lstm_layout(5, 3)].index("value/fc/w") < [
        n for n, _ in ref.lstm_layout(5, 3)
    ].index("policy/fc/w")


def test_decode_round_trips_a_vector_in_order():
    vector = np.arange(ref.expected_length("mlp", 4, 2), dtype=np.float32)
    tensors = decode_mlp(vector, 4, 2)
    assert list(tensors) == [n for n, _ in ref.mlp_layout(4, 2)]
    np.testing.assert_array_equal(np.concatenate([t.reshape(-1) for t in tensors.values()]), vector)
    assert tensors["ret_rms/count"].shape == () and float(tensors["ret_rms/count"]) == 2.0
    np.testing.assert_array_equal(tensors["ob_rms/sum"], [3, 4, 5, 6])
    assert float(tensors["ob_rms/count"]) == 11.0


@pytest.mark.parametrize("architecture", ["mlp", "lstm"])
@pytest.mark.parametrize("delta", [-1, 1])
def test_wrong_length_vector_is_refused_with_its_length(architecture, delta):
    n = ref.expected_length(architecture, 10, 3)
    vector = np.zeros(n + delta, dtype=np.float32)
    decoder = decode_mlp if architecture == "mlp" else decode_lstm
    with pytest.raises(ReferenceFormatError, match=rf"length {n + delta}\b.*{n}"):
        decoder(vector, 10, 3, source="vec.pkl")


def test_decode_refuses_2d_vector():
    with pytest.raises(ReferenceFormatError, match="1-D"):
        decode_parameters(np.zeros((2, 3), np.float32), "mlp", 1, 1)


# ------------------------------------------------------------------------------------------
# restricted unpickling
# ------------------------------------------------------------------------------------------


class _SystemPayload:
    """Unpickling this runs ``touch <marker>`` through ``os.system``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {shlex.quote(str(self.marker))}",))


class _ExecPayload:
    """Unpickling this creates ``marker`` through ``builtins.exec``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').close()",))


@pytest.mark.parametrize("payload_cls", [_SystemPayload, _ExecPayload])
def test_malicious_pickle_is_refused_and_does_not_run(tmp_path, payload_cls):
    # Control: the payload really does create its marker under plain pickle.
    control = tmp_path / "control-marker"
    pickle.loads(pickle.dumps(payload_cls(control), protocol=2))
    assert control.exists()

    marker = tmp_path / "marker"
    path = _write_pickle(tmp_path / "evil.pkl", payload_cls(marker))
    with pytest.raises(ReferenceFormatError) as info:
        load_parameter_vector(path)
    message = str(info.value)
    assert "evil.pkl" in message
    assert ("system" in message) if payload_cls is _SystemPayload else ("exec" in message)
    assert not marker.exists()


def test_malicious_pickle_refused_by_load_reference_agent(tmp_path):
    marker = tmp_path / "marker"
    path = _write_pickle(tmp_path / "evil.pkl", [_SystemPayload(marker)])
    with pytest.raises(ReferenceFormatError, match="refused"):
        load_reference_agent(path, "sumo-ants")
    assert not marker.exists()


def test_pickled_list_is_refused(tmp_path):
    path = _write_pickle(tmp_path / "list.pkl", [1.0, 2.0, 3.0])
    with pytest.raises(ReferenceFormatError, match=r"list\.pkl.*numpy array.*list"):
        load_parameter_vector(path)


def test_float64_array_is_refused(tmp_path):
    path = _write_pickle(tmp_path / "f64.pkl", np.zeros(5, dtype=np.float64))
    with pytest.raises(ReferenceFormatError, match=r"f64\.pkl.*float32.*float64"):
        load_parameter_vector(path)


def test_object_array_is_refused(tmp_path):
    path = _write_pickle(tmp_path / "obj.pkl", np.array([1.0, "a"], dtype=object))
    with pytest.raises(ReferenceFormatError, match=r"obj\.pkl"):
        load_parameter_vector(path)


def test_2d_array_is_refused(tmp_path):
    path = _write_pickle(tmp_path / "m.pkl", np.zeros((2, 3), dtype=np.float32))
    with pytest.raises(ReferenceFormatError, match=r"m\.pkl.*1-D.*\(2, 3\)"):
        load_parameter_vector(path)


def test_ndarray_subclass_is_refused(tmp_path):
    path = _write_pickle(tmp_path / "mat.pkl", np.ma.masked_array(np.zeros(3, np.float32)))
    with pytest.raises(ReferenceFormatError, match=r"mat\.pkl.*refused"):
        load_parameter_vector(path)


def test_garbage_and_truncated_pickles_are_refused(tmp_path):
    garbage = tmp_path / "garbage.pkl"
    garbage.write_bytes(b"this is not a pickle")
    with pytest.raises(ReferenceFormatError, match=r"garbage\.pkl"):
        load_parameter_vector(garbage)
    cut = tmp_path / "cut.pkl"
    cut.write_bytes(pickle.dumps(np.zeros(100, np.float32), protocol=2)[:-20])
    with pytest.raises(ReferenceFormatError, match=r"cut\.pkl"):
        load_parameter_vector(cut)


def test_missing_file_raises_file_not_found(tmp_path):
    missing = tmp_path / "nope.pkl"
    with pytest.raises(FileNotFoundError, match="nope.pkl"):
        load_parameter_vector(missing)
    with pytest.raises(FileNotFoundError, match="nope.pkl"):
        load_reference_agent(missing, "sumo-ants")


@pytest.mark.parametrize("module", ["numpy.core.multiarray", "numpy._core.multiarray"])
def test_float32_vector_loads_under_both_numpy_module_names(tmp_path, module):
    vector = np.linspace(-1, 1, 37, dtype=np.float32)
    data = pickle.dumps(vector, protocol=3)  # protocol 3 names globals as text, like the zoo
    for name in (b"numpy.core.multiarray", b"numpy._core.multiarray"):
        data = data.replace(name + b"\n_reconstruct", module.encode() + b"\n_reconstruct")
    assert module.encode() + b"\n_reconstruct" in data
    path = tmp_path / "v.pkl"
    path.write_bytes(data)
    loaded = load_parameter_vector(path)
    assert loaded.dtype == np.float32 and loaded.shape == (37,)
    np.testing.assert_array_equal(loaded, vector)


def test_protocol_4_float32_vector_loads(tmp_path):
    vector = np.arange(5, dtype=np.float32)
    loaded = load_parameter_vector(_write_pickle(tmp_path / "p4.pkl", vector, protocol=4))
    np.testing.assert_array_equal(loaded, vector)


# ------------------------------------------------------------------------------------------
# numerics against independent torch implementations (synthetic weights: always run)
# ------------------------------------------------------------------------------------------


def _check_lstm_against_torch(player: ReferenceLSTMPolicy, steps: int = 20, seed: int = 1):
    rng = np.random.default_rng(seed)
    obs_seq = _raw_obs(player, rng, steps)
    torch_mean = _torch_lstm_rollout(player.params, obs_seq, "policy")
    # Unclipped means first (zoo humanoids saturate the 0.4 bound often).
    state = player.initial_state(1)
    means = []
    for o in obs_seq:
        mean, state = player.step(o[None, :], state)
        means.append(mean[0])
    np.testing.assert_allclose(np.array(means), torch_mean, rtol=1e-9, atol=1e-9)
    expected = np.clip(torch_mean, -player.action_bound, player.action_bound)
    player.reset()
    got = np.array([player.act(o) for o in obs_seq])
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
    # The recurrence matters: a stateless replay of the later steps gives other actions.
    stateless = []
    for o in obs_seq[1:]:
        player.reset()
        stateless.append(player.act(o))
    assert not np.allclose(np.array(stateless), expected[1:], atol=1e-4)

    ret = player.params
    ret_mean = float(ret["ret_rms/sum"]) / float(ret["ret_rms/count"])
    ret_var = float(ret["ret_rms/sumsq"]) / float(ret["ret_rms/count"]) - ret_mean**2
    values_expected = _torch_lstm_rollout(player.params, obs_seq, "value")[:, 0]
    values_expected = values_expected * np.sqrt(max(ret_var, 1e-2)) + ret_mean
    player.reset()
    values = np.array([player.value(o) for o in obs_seq])
    np.testing.assert_allclose(values, values_expected, rtol=1e-6, atol=1e-6)


def _check_mlp_against_torch(player: ReferenceMLPPolicy, seed: int = 2):
    rng = np.random.default_rng(seed)
    obs = _raw_obs(player, rng, 16)
    with torch.no_grad():
        x = _torch_normalize(player.params, obs)
        mean = _torch_mlp_tower(player.params, "pol", "polfinal")(x).numpy()
        vpredz = _torch_mlp_tower(player.params, "vf", "vffinal")(x).numpy()[:, 0]
    np.testing.assert_allclose(player.action_mean(obs), mean, rtol=1e-9, atol=1e-9)
    expected = np.clip(mean, -player.action_bound, player.action_bound)
    actions, state = player.predict(obs)
    assert state is None and actions.shape == (16, player.action_dim)
    np.testing.assert_allclose(actions, expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(player.act(obs[3]), expected[3], rtol=1e-5, atol=1e-6)
    p = player.params
    ret_mean = float(p["ret_rms/sum"]) / float(p["ret_rms/count"])
    ret_std = np.sqrt(
        max(float(p["ret_rms/sumsq"]) / float(p["ret_rms/count"]) - ret_mean**2, 1e-2)
    )
    np.testing.assert_allclose(player.value(obs), vpredz * ret_std + ret_mean, rtol=1e-6)


def _synthetic_player(architecture: str, obs_dim: int = 11, act_dim: int = 5, seed: int = 0):
    params = _synthetic_params(architecture, obs_dim, act_dim, seed=seed)
    cls = ReferenceMLPPolicy if architecture == "mlp" else ReferenceLSTMPolicy
    return cls(params, obs_dim, act_dim, action_bound=1.0, name="synthetic")


def test_lstm_matches_torch_lstmcell_synthetic():
    _check_lstm_against_torch(_synthetic_player("lstm"))


def test_mlp_matches_torch_sequential_synthetic():
    _check_mlp_against_torch(_synthetic_player("mlp"))


def test_lstm_cell_step_gate_order():
    # One unit, zero input weights: z = b, so gates are (i, j, f, o) = b exactly.
    b = np.array([0.3, -0.7, 0.2, 1.1])
    h, c = ref.lstm_cell_step(
        np.zeros((1, 1)), np.zeros((1, 1)), np.full((1, 1), 0.5), np.zeros((2, 4)), b
    )

    def sig(v):
        return 1.0 / (1.0 + np.exp(-v))

    c_expected = 0.5 * sig(0.2 + 1.0) + sig(0.3) * np.tanh(-0.7)
    np.testing.assert_allclose(c, [[c_expected]], rtol=1e-12)
    np.testing.assert_allclose(h, [[np.tanh(c_expected) * sig(1.1)]], rtol=1e-12)


def test_lstm_predict_batched_resets_exactly_flagged_rows():
    player = _synthetic_player("lstm", seed=3)
    rng = np.random.default_rng(4)
    n, steps, restart_at, flagged = 4, 8, 5, np.array([False, True, False, True])
    obs = _raw_obs(player, rng, n * steps).reshape(steps, n, -1)

    # Reference: one act() player per row, reset where that row's episode restarts.
    expected = np.zeros((steps, n, player.action_dim), np.float32)
    no_reset = np.zeros_like(expected)
    for row in range(n):
        player.reset()
        for t in range(steps):
            if t == restart_at and flagged[row]:
                player.reset()
            expected[t, row] = player.act(obs[t, row])
        player.reset()
        for t in range(steps):
            no_reset[t, row] = player.act(obs[t, row])

    player.reset()
    kept_before = tuple(a.copy() for a in player.policy_state)
    state = None
    for t in range(steps):
        starts = flagged if t == restart_at else np.zeros(n, bool)
        if t == 0:
            starts = np.ones(n, bool)
        actions, state = player.predict(obs[t], state=state, episode_start=starts)
        assert actions.shape == (n, player.action_dim) and actions.dtype == np.float32
        assert state[0].shape == (n, 128) and state[1].shape == (n, 128)
        np.testing.assert_allclose(actions, expected[t], rtol=1e-6, atol=1e-7)
    # The flags had an effect on the flagged rows only.
    assert not np.allclose(expected[restart_at:, 1], no_reset[restart_at:, 1], atol=1e-5)
    np.testing.assert_array_equal(expected[:, 0], no_reset[:, 0])
    # predict() left act()'s own state alone.
    for a, b in zip(kept_before, player.policy_state, strict=True):
        np.testing.assert_array_equal(a, b)


def test_lstm_predict_does_not_mutate_given_state():
    player = _synthetic_player("lstm", seed=5)
    obs = _raw_obs(player, np.random.default_rng(6), 2)
    _, state = player.predict(obs)
    saved = tuple(a.copy() for a in state)
    player.predict(obs, state=state, episode_start=[True, True])
    for a, b in zip(saved, state, strict=True):
        np.testing.assert_array_equal(a, b)


def test_lstm_predict_single_observation_and_state_none():
    player = _synthetic_player("lstm", seed=7)
    obs = _raw_obs(player, np.random.default_rng(8), 3)
    action, state = player.predict(obs[0])
    assert action.shape == (player.action_dim,)
    assert state[0].shape == (1, 128) and state[1].shape == (1, 128)
    player.reset()
    np.testing.assert_allclose(action, player.act(obs[0]), rtol=1e-6, atol=1e-7)
    action2, _ = player.predict(obs[1], state=state, episode_start=np.array([False]))
    np.testing.assert_allclose(action2, player.act(obs[1]), rtol=1e-6, atol=1e-7)
    with pytest.raises(ValueError, match="state"):
        player.predict(obs[:2], state=state)
    with pytest.raises(ValueError, match="episode_start"):
        player.predict(obs[:2], episode_start=[True])


def test_act_reset_replays_and_state_persists():
    player = _synthetic_player("lstm", seed=9)
    obs = _raw_obs(player, np.random.default_rng(10), 3)
    first = [player.act(o) for o in obs]
    assert not np.allclose(player.act(obs[0]), first[0])  # state carried across calls
    player.reset()
    np.testing.assert_array_equal([player.act(o) for o in obs], first)


def test_observation_shape_is_checked():
    for architecture in ("mlp", "lstm"):
        player = _synthetic_player(architecture)
        with pytest.raises(ValueError, match=r"shape \(12,\)"):
            player.act(np.zeros(12))
        with pytest.raises(ValueError, match="shape"):
            player.act(np.zeros((2, 11)))
        with pytest.raises(ValueError, match="shape"):
            player.predict(np.zeros((2, 10)))
        with pytest.raises(NotImplementedError):
            player.predict(np.zeros(11), deterministic=False)


def test_normalization_floor_and_clip():
    player = _synthetic_player("mlp", seed=11)
    assert np.all(player.obs_std >= np.sqrt(1e-2) - 1e-12)
    assert np.any(np.isclose(player.obs_std, 0.1))  # the floored components
    z = player.normalize(player.obs_mean + 1e6)
    np.testing.assert_array_equal(z, 5.0)


def test_actions_are_clipped_to_bound():
    params = _synthetic_params("mlp", 6, 3, seed=12, scale=3.0)
    player = ReferenceMLPPolicy(params, 6, 3, action_bound=0.4)
    actions, _ = player.predict(_raw_obs(player, np.random.default_rng(13), 64))
    assert np.abs(actions).max() == pytest.approx(0.4)
    assert isinstance(player, ReferencePolicy)
    assert player.action_space.shape == (3,) and player.observation_space.shape == (6,)


# ------------------------------------------------------------------------------------------
# load_reference_agent on synthetic files (always run)
# ------------------------------------------------------------------------------------------


def test_load_reference_agent_synthetic_file(tmp_path):
    d, a = REFERENCE_GAMES["sumo-ants"][:2]
    params = _synthetic_params("lstm", d, a)
    path = _write_pickle(tmp_path / "fake_sumo.pkl", _flatten("lstm", params, d, a))
    player = load_reference_agent(path, "sumo-ants", seat=1)
    assert isinstance(player, ReferenceLSTMPolicy)
    assert (player.observation_dim, player.action_dim, player.action_bound) == (137, 8, 1.0)
    assert player.name == "fake_sumo" and player.seat == 1 and player.game == "sumo-ants"
    for name, value in params.items():
        np.testing.assert_array_equal(player.params[name], value)


def test_obs_dim_mismatch_synthetic(tmp_path):
    d, a = REFERENCE_GAMES["sumo-ants"][:2]
    path = _write_pickle(
        tmp_path / "fake_sumo.pkl", _flatten("lstm", _synthetic_params("lstm", d, a), d, a)
    )
    with pytest.raises(ReferenceFormatError, match=r"fake_sumo\.pkl.*obs dim 122.*obs dim 137"):
        load_reference_agent(path, "run-to-goal-ants")


def test_truncated_file_is_refused_with_length(tmp_path):
    d, a = REFERENCE_GAMES["run-to-goal-ants"][:2]
    vector = _flatten("mlp", _synthetic_params("mlp", d, a), d, a)
    path = _write_pickle(tmp_path / "cut.pkl", vector[:-1])
    with pytest.raises(ReferenceFormatError, match=rf"cut\.pkl.*{vector.size}.*{vector.size - 1}"):
        load_reference_agent(path, "run-to-goal-ants")


def test_unknown_game_and_bad_seat(tmp_path):
    with pytest.raises(ValueError, match="valid names: .*sumo-ants.*kick-and-defend"):
        load_reference_agent(tmp_path / "x.pkl", "sumo-robots")
    for seat in (2, -1, True):
        with pytest.raises(ValueError, match="seat"):
            load_reference_agent(tmp_path / "x.pkl", "sumo-ants", seat=seat)


def test_nonpositive_filter_count_is_refused():
    params = _synthetic_params("mlp", 4, 2)
    params["ob_rms/count"] = np.float32(0.0).reshape(())
    with pytest.raises(ReferenceFormatError, match="count"):
        ReferenceMLPPolicy(params, 4, 2, 1.0)


# ------------------------------------------------------------------------------------------
# the released files
# ------------------------------------------------------------------------------------------


@needs_zoo
def test_zoo_directory_holds_exactly_the_readme_files():
    present = {p.name for p in ZOO_DIR.iterdir() if p.name.startswith("agent-zoo")}
    assert present == set(README_TABLE)


@needs_zoo
@pytest.mark.parametrize("file_name", sorted(README_TABLE))
def test_zoo_file_decodes_fully_and_plays(file_name):
    game, seat = README_TABLE[file_name]
    spec = REFERENCE_GAMES[game]
    path = ZOO_DIR / file_name
    vector = load_parameter_vector(path)
    tensors = decode_parameters(vector, spec.architecture, spec.obs_dim, spec.act_dim)
    assert sum(t.size for t in tensors.values()) == vector.size
    if spec.architecture == "mlp":
        assert vector.size == 130 * spec.obs_dim + 66 * spec.act_dim + 8517
    else:
        assert vector.size == 258 * spec.obs_dim + 130 * spec.act_dim + 263557
    # Sanity of the filter layout: both filters saw the same number of samples.
    assert float(tensors["ret_rms/count"]) > 0
    assert float(tensors["ret_rms/count"]) == float(tensors["ob_rms/count"])
    assert np.all(tensors["ob_rms/sumsq"] >= 0)
    assert np.all((tensors["logstd"] < 1.0) & (tensors["logstd"] > -5.0))

    player = load_reference_agent(path, game, seat=seat)
    assert player.seat == seat and player.num_parameters == vector.size
    assert player.name and player.name in file_name
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = player.act(_raw_obs(player, rng))
        assert action.shape == (spec.act_dim,) and action.dtype == np.float32
        assert np.all(np.isfinite(action))
        assert np.all(np.abs(action) <= spec.action_bound)
    extreme = player.act(np.full(spec.obs_dim, 1e6, np.float32))
    assert np.all(np.isfinite(extreme)) and np.all(np.abs(extreme) <= spec.action_bound)
    actions, _ = player.predict(_raw_obs(player, rng, 3))
    assert actions.shape == (3, spec.act_dim) and np.all(np.isfinite(actions))


@needs_zoo
@pytest.mark.parametrize("file_name", LSTM_FILES)
def test_zoo_lstm_matches_torch(file_name):
    game, _ = README_TABLE[file_name]
    player = load_reference_agent(ZOO_DIR / file_name, game)
    assert isinstance(player, ReferenceLSTMPolicy)
    _check_lstm_against_torch(player)


@needs_zoo
@pytest.mark.parametrize("file_name", MLP_FILES)
def test_zoo_mlp_matches_torch(file_name):
    game, _ = README_TABLE[file_name]
    player = load_reference_agent(ZOO_DIR / file_name, game)
    assert isinstance(player, ReferenceMLPPolicy)
    _check_mlp_against_torch(player)


@needs_zoo
def test_zoo_obs_dim_mismatch_is_clear():
    path = ZOO_DIR / "agent-zoo_sumo_ants_agent_parameters-v1.pkl"
    with pytest.raises(ReferenceFormatError) as info:
        load_reference_agent(path, "run-to-goal-ants")
    message = str(info.value)
    assert path.name in message
    assert "obs dim 122" in message and "obs dim 137" in message and "sumo-ants" in message


@needs_zoo
def test_zoo_truncated_vector_is_refused(tmp_path):
    vector = load_parameter_vector(ZOO_DIR / "agent-zoo_sumo_humans_agent_parameters-v1.pkl")
    with pytest.raises(ReferenceFormatError, match=str(vector.size - 1)):
        decode_lstm(vector[:-1], 395, 17)
    path = _write_pickle(tmp_path / "short.pkl", vector[:-1], protocol=3)
    with pytest.raises(ReferenceFormatError, match=rf"short\.pkl.*{vector.size - 1}"):
        load_reference_agent(path, "sumo-humans")


# ----------------------------------------------------------------- players in the product
@needs_zoo
def test_reference_agent_is_a_view_opponent_and_an_evaluation_player():
    import gymnasium

    import sb3_selfplay  # noqa: F401
    from sb3_selfplay.evaluate import play_match

    path = ZOO_DIR / "agent-zoo_run-to-goal_ants_agent2_parameters-v1.pkl"
    opponent = load_reference_agent(path, "run-to-goal-ants", seat=1)
    env = gymnasium.make("sb3_selfplay/RunToGoalAnts-v0", opponent=opponent, seat=0)
    obs, info = env.reset(seed=0)
    assert info["opponent"] == opponent.name
    start_x = env.unwrapped.game.agents[1].com(env.unwrapped.game.data)[0]
    for _ in range(100):
        obs, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        if terminated:
            break
    # the released runner heads for its goal at x = -4 against a motionless learner
    assert env.unwrapped.game.agents[1].com(env.unwrapped.game.data)[0] < start_x - 1.0
    seat0 = load_reference_agent(
        ZOO_DIR / "agent-zoo_run-to-goal_ants_agent1_parameters-v1.pkl", "run-to-goal-ants", seat=0
    )
    result = play_match("run-to-goal-ants", seat0, "zero", n_games=3, seat_a=0)
    assert result.wins >= 2, result
