"""A lean numpy copy of an SB3 policy's actor, for frozen opponents.

An opponent acts on one observation at a time, thousands of times per second, so the fixed cost
of a torch call (tensor conversion, autograd bookkeeping, module dispatch, building a
distribution object) dominates the arithmetic of the paper's small networks: about 130 µs per
``get_distribution`` against about 15 µs for the same matrix products in numpy.
:func:`extract_actor` copies the actor's weights once into float32 numpy arrays; the
:class:`NumpyActor` then computes the Gaussian's mean (and carries the LSTM state) in numpy.

Supported (everything else returns ``None`` from :func:`extract_actor` and the caller keeps the
torch path): PPO ``ActorCriticPolicy`` and sb3-contrib ``RecurrentActorCriticPolicy`` with a
Box observation and action space, a ``FlattenExtractor`` or
:class:`~sb3_selfplay.policies.ReLUEmbedding` features extractor, an MLP of ``Linear`` layers
and element-wise activations (Tanh, ReLU, ELU, LeakyReLU, SiLU, Sigmoid, Identity), one
LSTM layer not shared with the critic, a diagonal Gaussian with state-independent ``log_std``,
no gSDE and no squashing.

The arithmetic follows torch's: ``x @ W.T + b`` per linear layer (float32), PyTorch's LSTM cell
(gates ``i, f, g, o``; ``c' = f c + i g``, ``h' = o tanh(c')``), and a sample
``mean + exp(log_std) * noise`` with ``noise ~ N(0, 1)``. Results agree with torch to float32
rounding (the order of the sums in a matrix product may differ), not bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from gymnasium import spaces
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor

from sb3_selfplay.policies import ReLUEmbedding

__all__ = ["NumpyActor", "extract_actor"]

Array = np.ndarray
Layer = tuple[Array, Array] | Callable[[Array], Array]


def _sigmoid(x: Array) -> Array:
    return 1.0 / (1.0 + np.exp(-x))


def _relu(x: Array) -> Array:
    return np.maximum(x, 0)


def _elu(x: Array) -> Array:
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))


def _leaky_relu(x: Array, slope: float) -> Array:
    return np.where(x >= 0, x, x * np.float32(slope))


def _silu(x: Array) -> Array:
    return x * _sigmoid(x)


def _activation(module: torch.nn.Module) -> Callable[[Array], Array] | None:
    """The numpy version of an element-wise activation module, or ``None``."""
    if type(module) is torch.nn.Tanh:
        return np.tanh
    if type(module) is torch.nn.ReLU:
        return _relu
    if type(module) is torch.nn.ELU and module.alpha == 1.0:
        return _elu
    if type(module) is torch.nn.LeakyReLU:
        slope = float(module.negative_slope)
        return lambda x: _leaky_relu(x, slope)
    if type(module) is torch.nn.SiLU:
        return _silu
    if type(module) is torch.nn.Sigmoid:
        return _sigmoid
    return None


def _f32(tensor: torch.Tensor) -> Array:
    return np.ascontiguousarray(tensor.detach().cpu().numpy(), dtype=np.float32)


def _linear(module: torch.nn.Linear) -> tuple[Array, Array]:
    """``(W.T, b)`` so that the layer is ``x @ W.T + b``."""
    weight = _f32(module.weight)
    bias = _f32(module.bias) if module.bias is not None else np.zeros(weight.shape[0], np.float32)
    return np.ascontiguousarray(weight.T), bias


def _sequence(modules: list[torch.nn.Module]) -> list[Layer] | None:
    """Numpy layers for a chain of Linear/activation/Flatten/Identity modules, or ``None``."""
    layers: list[Layer] = []
    for module in modules:
        if isinstance(module, torch.nn.Sequential):
            inner = _sequence(list(module))
            if inner is None:
                return None
            layers += inner
        elif type(module) is torch.nn.Linear:
            layers.append(_linear(module))
        elif type(module) in (torch.nn.Identity, torch.nn.Flatten):
            continue  # one observation at a time: the input is already a flat vector
        else:
            activation = _activation(module)
            if activation is None:
                return None
            layers.append(activation)
    return layers


def _extractor(extractor: torch.nn.Module) -> list[Layer] | None:
    if type(extractor) is FlattenExtractor:
        return []
    if type(extractor) is ReLUEmbedding:
        return [_linear(extractor.linear), _relu]
    return None


class NumpyActor:
    """The mean of a policy's action distribution, computed in numpy.

    :param layers: before the LSTM (features extractor, or the whole actor for an MLP policy)
    :param lstm: ``(W_ih.T, W_hh.T, b_ih + b_hh)`` with the gates reordered to ``i, f, o, g``,
        or ``None``
    :param head: after the LSTM (``mlp_extractor.policy_net``, then ``action_net``)
    :param log_std: the Gaussian's state-independent log standard deviation
    """

    def __init__(
        self,
        layers: list[Layer],
        lstm: tuple[Array, Array, Array] | None,
        head: list[Layer],
        log_std: Array,
    ) -> None:
        self.layers = layers
        self.lstm = lstm
        self.head = head
        self.log_std = log_std
        self.std = np.exp(log_std).astype(np.float32)
        self.hidden_size = 0 if lstm is None else lstm[1].shape[0]

    @property
    def recurrent(self) -> bool:
        """Whether the actor carries an LSTM state."""
        return self.lstm is not None

    def initial_state(self) -> tuple[Array, Array]:
        """Zero hidden and cell state (empty arrays for a feed-forward actor)."""
        zeros = np.zeros(self.hidden_size, dtype=np.float32)
        return zeros, zeros.copy()

    @staticmethod
    def _run(layers: list[Layer], x: Array) -> Array:
        for layer in layers:
            if isinstance(layer, tuple):
                x = x @ layer[0]
                x += layer[1]
            elif layer is np.tanh:
                np.tanh(x, out=x)
            else:
                x = layer(x)
        return x

    def mean(
        self, observation: Array, state: tuple[Array, Array] | None = None
    ) -> tuple[Array, tuple[Array, Array] | None]:
        """The distribution's mean for one normalized observation, and the next LSTM state.

        :param observation: one normalized float32 observation
        :param state: ``(h, c)`` for a recurrent actor (see :meth:`initial_state`)
        :return: the mean action (unclipped) and the new state (``None`` without an LSTM)
        """
        x = self._run(self.layers, observation.reshape(-1))
        if self.lstm is not None:
            assert state is not None
            w_ih, w_hh, bias = self.lstm
            h, c = state
            gates = x @ w_ih
            gates += h @ w_hh
            gates += bias
            n = self.hidden_size
            sig = _sigmoid(gates[: 3 * n])
            c = sig[n : 2 * n] * c + sig[:n] * np.tanh(gates[3 * n :])
            h = sig[2 * n :] * np.tanh(c)
            state = (h, c)
            x = h
        return self._run(self.head, x), state


def _lstm(lstm: torch.nn.LSTM) -> tuple[Array, Array, Array] | None:
    if (
        lstm.num_layers != 1
        or lstm.bidirectional
        or getattr(lstm, "proj_size", 0)
        or not lstm.bias
        or lstm.batch_first
    ):
        return None
    w_ih, w_hh = _f32(lstm.weight_ih_l0), _f32(lstm.weight_hh_l0)
    bias = _f32(lstm.bias_ih_l0) + _f32(lstm.bias_hh_l0)
    n = lstm.hidden_size
    order = np.r_[0:n, n : 2 * n, 3 * n : 4 * n, 2 * n : 3 * n]  # i, f, g, o -> i, f, o, g
    return (
        np.ascontiguousarray(w_ih[order].T),
        np.ascontiguousarray(w_hh[order].T),
        np.ascontiguousarray(bias[order]),
    )


def extract_actor(policy: torch.nn.Module) -> NumpyActor | None:
    """Copy a policy's actor into numpy, or ``None`` when it is not a supported kind.

    :param policy: an SB3 ``ActorCriticPolicy`` or sb3-contrib ``RecurrentActorCriticPolicy``
    :return: the numpy actor, or ``None`` (keep using torch)
    """
    if not isinstance(policy, ActorCriticPolicy):
        return None
    if not isinstance(policy.observation_space, spaces.Box) or not isinstance(
        policy.action_space, spaces.Box
    ):
        return None
    if policy.use_sde or policy.squash_output:
        return None
    if type(policy.action_dist) is not DiagGaussianDistribution:
        return None
    if policy.observation_space.dtype == np.uint8 and policy.normalize_images:
        return None  # images would need /255 preprocessing
    if policy.share_features_extractor:
        extractor = policy.features_extractor
    else:
        extractor = policy.pi_features_extractor
    layers = _extractor(extractor)
    if layers is None:
        return None
    lstm = None
    if isinstance(policy, RecurrentActorCriticPolicy):
        if policy.lstm_actor is None or getattr(policy, "shared_lstm", False):
            return None
        lstm = _lstm(policy.lstm_actor)
        if lstm is None:
            return None
    net = _sequence([policy.mlp_extractor.policy_net])
    out = _sequence([policy.action_net])
    if net is None or out is None:
        return None
    log_std = _f32(policy.log_std).reshape(-1)
    if lstm is None:
        return NumpyActor(layers + net + out, None, [], log_std)
    return NumpyActor(layers, lstm, net + out, log_std)
