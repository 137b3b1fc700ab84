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

A snapshot of a covered kind gets its actor without the torch policy being built at all:
:func:`actor_spec` reads the architecture from the recorded class and kwargs,
:func:`state_shapes` gives the ``state_dict`` keys and shapes that architecture has (so a file
can be checked against it), :func:`actor_from_state` makes the same arrays from the file's
tensors, and :func:`actor_state` turns them back into tensors when the torch policy is wanted
after all.

The arithmetic follows torch's: ``x @ W.T + b`` per linear layer (float32), PyTorch's LSTM cell
(gates ``i, f, g, o``; ``c' = f c + i g``, ``h' = o tanh(c')``), and a sample
``mean + exp(log_std) * noise`` with ``noise ~ N(0, 1)``. Results agree with torch to float32
rounding (the order of the sums in a matrix product may differ), not bit for bit.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from gymnasium import spaces
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor

from sb3_selfplay.codecs import ALLOWED_POLICY_KWARGS
from sb3_selfplay.policies import ReLUEmbedding

__all__ = [
    "ActorSpec",
    "NumpyActor",
    "actor_from_state",
    "actor_keys",
    "actor_spec",
    "actor_state",
    "extract_actor",
    "state_shapes",
]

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


#: numpy versions of the element-wise activations, by the name a snapshot records them with;
#: ``None`` for Identity (no layer); ELU and LeakyReLU with their default parameters
_ACTIVATIONS: dict[str, Callable[[Array], Array] | None] = {
    "Tanh": np.tanh,
    "ReLU": _relu,
    "ELU": _elu,
    "LeakyReLU": functools.partial(_leaky_relu, slope=0.01),
    "SiLU": _silu,
    "Sigmoid": _sigmoid,
    "Identity": None,
}


def _activation(module: torch.nn.Module) -> Callable[[Array], Array] | None:
    """The numpy version of an element-wise activation module, or ``None``."""
    if type(module) is torch.nn.Tanh:
        return np.tanh
    if type(module) is torch.nn.ReLU:
        return _relu
    if type(module) is torch.nn.ELU and module.alpha == 1.0:
        return _elu
    if type(module) is torch.nn.LeakyReLU:
        return functools.partial(_leaky_relu, slope=float(module.negative_slope))
    if type(module) is torch.nn.SiLU:
        return _silu
    if type(module) is torch.nn.Sigmoid:
        return _sigmoid
    return None


def _f32(tensor: torch.Tensor) -> Array:
    """A float32 numpy copy of a tensor (a view when it already is float32 on CPU); other
    dtypes are cast by torch, as ``load_state_dict`` casts them into a float32 parameter."""
    tensor = tensor.detach().cpu()
    if tensor.dtype != torch.float32:
        tensor = tensor.to(torch.float32)
    return np.ascontiguousarray(tensor.numpy(), dtype=np.float32)


def _linear_arrays(weight: torch.Tensor, bias: torch.Tensor | None) -> tuple[Array, Array]:
    """``(W.T, b)`` so that the layer is ``x @ W.T + b``; copies that share no memory with the
    tensors (which may map a file)."""
    w = _f32(weight)
    b = _f32(bias).copy() if bias is not None else np.zeros(w.shape[0], np.float32)
    return np.ascontiguousarray(w.T), b


def _linear(module: torch.nn.Linear) -> tuple[Array, Array]:
    """``(W.T, b)`` of a ``Linear`` module."""
    return _linear_arrays(module.weight, module.bias)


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

    @property
    def nbytes(self) -> int:
        """Bytes of the actor's arrays."""
        arrays = [self.log_std, self.std, *(self.lstm or ())]
        for layer in (*self.layers, *self.head):
            if isinstance(layer, tuple):
                arrays += layer
        return sum(int(array.nbytes) for array in arrays)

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
    return _lstm_arrays(lstm.weight_ih_l0, lstm.weight_hh_l0, lstm.bias_ih_l0, lstm.bias_hh_l0)


@functools.lru_cache(maxsize=16)
def _gate_order(n: int) -> Array:
    """Row order that turns PyTorch's gates ``i, f, g, o`` into ``i, f, o, g`` (its own
    inverse: it swaps the last two blocks). Shared: do not modify."""
    order = np.r_[0:n, n : 2 * n, 3 * n : 4 * n, 2 * n : 3 * n]
    order.flags.writeable = False
    return order


def _lstm_arrays(
    weight_ih: torch.Tensor, weight_hh: torch.Tensor, bias_ih: torch.Tensor, bias_hh: torch.Tensor
) -> tuple[Array, Array, Array]:
    """``(W_ih.T, W_hh.T, b_ih + b_hh)`` of one LSTM layer, gates reordered to ``i, f, o, g``."""
    w_ih, w_hh = _f32(weight_ih), _f32(weight_hh)
    bias = _f32(bias_ih) + _f32(bias_hh)
    order = _gate_order(w_hh.shape[1])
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
    log_std = _f32(policy.log_std).reshape(-1).copy()
    if lstm is None:
        return NumpyActor(layers + net + out, None, [], log_std)
    return NumpyActor(layers, lstm, net + out, log_std)


# --------------------------------------------------------------------------------------------
# The actor straight from a snapshot's tensors, without building the torch policy

_MAX_WIDTH = 2**20
_EMBEDDING_ALIASES = ("features_extractor", "pi_features_extractor", "vf_features_extractor")


@dataclass(frozen=True)
class ActorSpec:
    """A policy's architecture as a snapshot declares it, for the kinds that
    :func:`actor_from_state` builds without torch modules (see :func:`actor_spec`).

    :param policy_class: ``"ActorCriticPolicy"`` or ``"RecurrentActorCriticPolicy"``
    :param obs_dim: flattened observation size
    :param act_dim: flattened action size (the Gaussian's dimension)
    :param embedding: width of the :class:`~sb3_selfplay.policies.ReLUEmbedding`, 0 for a
        ``FlattenExtractor``
    :param share_features_extractor: whether actor and critic share the features extractor
    :param pi: widths of the actor's MLP (``mlp_extractor.policy_net``)
    :param vf: widths of the critic's MLP (``mlp_extractor.value_net``)
    :param activation: the MLP's activation, by name
    :param lstm_hidden: the LSTM's width, 0 for a feed-forward policy
    :param critic_lstm: a recurrent policy's ``enable_critic_lstm`` (else a ``critic`` Linear)
    """

    policy_class: str
    obs_dim: int
    act_dim: int
    embedding: int
    share_features_extractor: bool
    pi: tuple[int, ...]
    vf: tuple[int, ...]
    activation: str
    lstm_hidden: int = 0
    critic_lstm: bool = False

    @property
    def recurrent(self) -> bool:
        """Whether the policy has an LSTM."""
        return self.lstm_hidden > 0


def _width(value: object) -> int | None:
    """A layer width as SB3 takes it (an int in ``[1, 2**20]``), else ``None``."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= _MAX_WIDTH:
        return None
    return value


def _widths(values: object) -> tuple[int, ...] | None:
    if not isinstance(values, list):
        return None
    widths = tuple(_width(value) for value in values)
    return None if None in widths else widths  # type: ignore[return-value]


def _net_arch(value: object) -> tuple[tuple[int, ...], tuple[int, ...]] | None:
    """``(pi, vf)`` widths of a recorded ``net_arch`` as SB3's ``MlpExtractor`` reads it."""
    if value is None:  # SB3's default for a non-CNN extractor
        return (64, 64), (64, 64)
    if isinstance(value, dict):
        if not set(value) <= {"pi", "vf"}:
            return None
        pi, vf = _widths(value.get("pi", [])), _widths(value.get("vf", []))
        return None if pi is None or vf is None else (pi, vf)
    widths = _widths(value)
    return None if widths is None else (widths, widths)


def actor_spec(
    policy_class: str,
    kwargs: object,
    observation_space: spaces.Space,
    action_space: spaces.Space,
) -> ActorSpec | None:
    """The architecture of a recorded policy when :func:`actor_from_state` covers its kind.

    Covered: ``ActorCriticPolicy`` and ``RecurrentActorCriticPolicy`` with Box spaces, a
    ``FlattenExtractor`` or a ``ReLUEmbedding`` (``features_dim`` only), an MLP of Linear
    layers with an activation numpy computes (Tanh, ReLU, ELU, LeakyReLU, SiLU, Sigmoid,
    Identity), a Gaussian without gSDE or squashing, and for a recurrent policy one LSTM layer
    without extra ``lstm_kwargs``, not shared with the critic. Every recorded value must be of
    the type SB3 expects, so that building the torch policy from it cannot fail; anything else
    (including what would make SB3's constructor raise) gives ``None``, and the caller builds
    the torch policy as before.

    :param policy_class: the recorded policy class name
    :param kwargs: the recorded ``policy_kwargs`` in their JSON form (classes by name)
    :param observation_space: the policy's observation space
    :param action_space: the policy's action space
    :return: the architecture, or ``None`` when the kind is not covered
    """
    if policy_class not in ("ActorCriticPolicy", "RecurrentActorCriticPolicy"):
        return None
    recurrent = policy_class == "RecurrentActorCriticPolicy"
    # the keys a snapshot may record for this class (the codec's allowlist)
    if not isinstance(kwargs, dict) or not set(kwargs) <= ALLOWED_POLICY_KWARGS[policy_class]:
        return None
    if not isinstance(observation_space, spaces.Box) or not isinstance(action_space, spaces.Box):
        return None
    normalize_images = kwargs.get("normalize_images", True)
    if not isinstance(normalize_images, bool):
        return None
    if observation_space.dtype == np.uint8 and normalize_images:
        return None  # images would need /255 preprocessing
    obs_dim = int(np.prod(observation_space.shape, dtype=np.int64))
    act_dim = int(np.prod(action_space.shape, dtype=np.int64))
    if obs_dim < 1 or act_dim < 1:
        return None
    if kwargs.get("use_sde", False) is not False or kwargs.get("squash_output", False) is not False:
        return None
    log_std_init = kwargs.get("log_std_init", 0.0)
    if isinstance(log_std_init, bool) or not isinstance(log_std_init, (int, float)):
        return None
    activation = kwargs.get("activation_fn", "Tanh")
    if not isinstance(activation, str) or activation not in _ACTIVATIONS:
        return None
    share = kwargs.get("share_features_extractor", True)
    if not isinstance(share, bool):
        return None
    extractor = kwargs.get("features_extractor_class", "FlattenExtractor")
    extractor_kwargs = kwargs.get("features_extractor_kwargs") or {}
    if not isinstance(extractor_kwargs, dict):
        return None
    if extractor == "FlattenExtractor" and not extractor_kwargs:
        embedding = 0
    elif extractor == "ReLUEmbedding" and set(extractor_kwargs) <= {"features_dim"}:
        width = _width(extractor_kwargs.get("features_dim", 128))
        if width is None:
            return None
        embedding = width
    else:
        return None
    arch = _net_arch(kwargs.get("net_arch"))
    if arch is None:
        return None
    lstm_hidden, critic_lstm = 0, False
    if recurrent:
        hidden = _width(kwargs.get("lstm_hidden_size", 256))
        layers = kwargs.get("n_lstm_layers", 1)
        critic = kwargs.get("enable_critic_lstm", True)
        if (
            hidden is None
            or isinstance(layers, bool)
            or layers != 1
            or kwargs.get("shared_lstm", False) is not False
            or not isinstance(critic, bool)
            or kwargs.get("lstm_kwargs") not in (None, {})
        ):
            return None
        lstm_hidden, critic_lstm = hidden, critic
    return ActorSpec(
        policy_class=policy_class,
        obs_dim=obs_dim,
        act_dim=act_dim,
        embedding=embedding,
        share_features_extractor=share,
        pi=arch[0],
        vf=arch[1],
        activation=activation,
        lstm_hidden=lstm_hidden,
        critic_lstm=critic_lstm,
    )


def _lstm_shapes(prefix: str, inputs: int, hidden: int) -> dict[str, tuple[int, ...]]:
    return {
        f"{prefix}.weight_ih_l0": (4 * hidden, inputs),
        f"{prefix}.weight_hh_l0": (4 * hidden, hidden),
        f"{prefix}.bias_ih_l0": (4 * hidden,),
        f"{prefix}.bias_hh_l0": (4 * hidden,),
    }


def state_shapes(spec: ActorSpec) -> dict[str, tuple[int, ...]]:
    """The keys and shapes of the torch policy's ``state_dict``, in its order, without building
    it (``tests/test_direct_build.py`` compares them with SB3's for many architectures).

    :param spec: the declared architecture
    :return: key -> shape, ordered as ``policy.state_dict()``
    """
    shapes: dict[str, tuple[int, ...]] = {"log_std": (spec.act_dim,)}
    features = spec.obs_dim
    if spec.embedding:
        for prefix in _EMBEDDING_ALIASES:  # registered under all three names (aliases)
            shapes[f"{prefix}.linear.weight"] = (spec.embedding, spec.obs_dim)
            shapes[f"{prefix}.linear.bias"] = (spec.embedding,)
        features = spec.embedding
    latent = {}
    for branch, widths in (("policy_net", spec.pi), ("value_net", spec.vf)):
        last = spec.lstm_hidden if spec.recurrent else features
        for index, width in enumerate(widths):
            shapes[f"mlp_extractor.{branch}.{2 * index}.weight"] = (width, last)
            shapes[f"mlp_extractor.{branch}.{2 * index}.bias"] = (width,)
            last = width
        latent[branch] = last
    shapes["action_net.weight"] = (spec.act_dim, latent["policy_net"])
    shapes["action_net.bias"] = (spec.act_dim,)
    shapes["value_net.weight"] = (1, latent["value_net"])
    shapes["value_net.bias"] = (1,)
    if spec.recurrent:
        shapes.update(_lstm_shapes("lstm_actor", features, spec.lstm_hidden))
        if spec.critic_lstm:
            shapes.update(_lstm_shapes("lstm_critic", features, spec.lstm_hidden))
        else:
            shapes["critic.weight"] = (spec.lstm_hidden, features)
            shapes["critic.bias"] = (spec.lstm_hidden,)
    return shapes


def _actor_linears(spec: ActorSpec) -> list[tuple[str, ...]]:
    """The actor's Linear layers in order, each as the state-dict prefixes it is loaded from.

    The embedding is one module registered under several names: ``load_state_dict`` copies each
    name's tensors into it in turn, so the last name's win, and the others are aliases (all
    three when the extractor is shared, else ``features_extractor`` and
    ``pi_features_extractor``).
    """
    linears: list[tuple[str, ...]] = []
    if spec.embedding:
        aliases = _EMBEDDING_ALIASES if spec.share_features_extractor else _EMBEDDING_ALIASES[:2]
        linears.append(tuple(f"{alias}.linear" for alias in aliases))
    linears += [(f"mlp_extractor.policy_net.{2 * index}",) for index in range(len(spec.pi))]
    linears.append(("action_net",))
    return linears


def actor_keys(spec: ActorSpec) -> frozenset[str]:
    """The state-dict keys whose values :func:`actor_state` recovers from the numpy actor.

    :param spec: the declared architecture
    :return: the keys (the LSTM's two biases are not among them: the actor keeps their sum)
    """
    keys = {"log_std"}
    for prefixes in _actor_linears(spec):
        keys.update(f"{prefix}.{name}" for prefix in prefixes for name in ("weight", "bias"))
    if spec.recurrent:
        keys.update(("lstm_actor.weight_ih_l0", "lstm_actor.weight_hh_l0"))
    return frozenset(keys)


def actor_from_state(spec: ActorSpec, state: dict[str, torch.Tensor]) -> NumpyActor:
    """The numpy actor of a policy straight from its ``state_dict`` tensors.

    The arrays are the ones :func:`extract_actor` makes from the torch policy that
    ``load_state_dict(state)`` would give (the same float32 values, the same layout), so the
    actions are the same bit for bit.

    :param spec: the declared architecture
    :param state: the policy's tensors (keys and shapes checked against
        :func:`state_shapes`; any floating dtype)
    :return: the numpy actor
    """
    activation = _ACTIVATIONS[spec.activation]
    linears = [
        _linear_arrays(state[f"{prefixes[-1]}.weight"], state[f"{prefixes[-1]}.bias"])
        for prefixes in _actor_linears(spec)
    ]
    layers: list[Layer] = []
    if spec.embedding:
        layers += [linears.pop(0), _relu]
    head: list[Layer] = []
    for layer in linears[:-1]:
        head.append(layer)
        if activation is not None:
            head.append(activation)
    head.append(linears[-1])
    log_std = _f32(state["log_std"]).reshape(-1).copy()
    if not spec.recurrent:
        return NumpyActor(layers + head, None, [], log_std)
    lstm = _lstm_arrays(
        state["lstm_actor.weight_ih_l0"],
        state["lstm_actor.weight_hh_l0"],
        state["lstm_actor.bias_ih_l0"],
        state["lstm_actor.bias_hh_l0"],
    )
    return NumpyActor(layers, lstm, head, log_std)


def actor_state(spec: ActorSpec, actor: NumpyActor) -> dict[str, torch.Tensor]:
    """The inverse of :func:`actor_from_state` for the keys of :func:`actor_keys`: float32
    tensors that load into the torch policy the values the actor computes with.

    :param spec: the declared architecture
    :param actor: the actor :func:`actor_from_state` built
    :return: key -> tensor, for every key of :func:`actor_keys`
    """
    state = {"log_std": torch.from_numpy(actor.log_std.copy())}
    linears = [layer for layer in (*actor.layers, *actor.head) if isinstance(layer, tuple)]
    for prefixes, (weight_t, bias) in zip(_actor_linears(spec), linears, strict=True):
        for prefix in prefixes:
            state[f"{prefix}.weight"] = torch.from_numpy(np.ascontiguousarray(weight_t.T))
            state[f"{prefix}.bias"] = torch.from_numpy(bias.copy())
    if actor.lstm is not None:
        inverse = _gate_order(actor.hidden_size)  # swapping two blocks is its own inverse
        state["lstm_actor.weight_ih_l0"] = torch.from_numpy(
            np.ascontiguousarray(actor.lstm[0].T[inverse])
        )
        state["lstm_actor.weight_hh_l0"] = torch.from_numpy(
            np.ascontiguousarray(actor.lstm[1].T[inverse])
        )
    return state
