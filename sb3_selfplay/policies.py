"""The paper's policy networks as ready-made SB3 ``policy_kwargs``.

Bansal et al. (2018) train two kinds of agents:

* an MLP: two hidden layers of 128 units, separate for the policy and the value function, for
  PPO's ``"MlpPolicy"`` (a Gaussian with a learned state-independent log-std, SB3's default);
* an LSTM: a 128-unit ReLU input layer, a 128-unit LSTM and a linear output, again separate for
  the actor and the critic, for sb3-contrib's ``RecurrentPPO`` with ``"MlpLstmPolicy"``.

How the LSTM settings map onto sb3-contrib's ``RecurrentActorCriticPolicy`` (checked against its
source): ``features_extractor_class=ReLUEmbedding`` with ``share_features_extractor=False`` builds
two embeddings (``pi_features_extractor`` and ``vf_features_extractor``); ``shared_lstm=False``
with ``enable_critic_lstm=True`` builds two LSTMs (``lstm_actor`` and ``lstm_critic``);
``net_arch=dict(pi=[], vf=[])`` leaves the MLP extractor empty so ``action_net`` and
``value_net`` are the linear outputs applied directly to the LSTM outputs.
"""

from __future__ import annotations

import copy
from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

__all__ = [
    "LSTM_POLICY_KWARGS",
    "MLP_POLICY_KWARGS",
    "ReLUEmbedding",
    "lstm_policy_kwargs",
    "mlp_policy_kwargs",
]


class ReLUEmbedding(BaseFeaturesExtractor):
    """Flatten the observation, then one fully connected layer with a ReLU.

    This is the paper's input layer in front of the LSTM.

    :param observation_space: the observation space of the environment
    :param features_dim: number of output units
    """

    def __init__(self, observation_space: spaces.Space, features_dim: int = 128) -> None:
        if int(features_dim) <= 0:
            raise ValueError(f"ReLUEmbedding: features_dim must be positive, got {features_dim}")
        super().__init__(observation_space, int(features_dim))
        self.flatten = torch.nn.Flatten()
        self.linear = torch.nn.Linear(get_flattened_obs_dim(observation_space), int(features_dim))
        self.activation = torch.nn.ReLU()

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """Embed a batch of observations.

        :param observations: tensor of shape ``(batch, *observation_shape)``
        :return: tensor of shape ``(batch, features_dim)``
        """
        return self.activation(self.linear(self.flatten(observations)))


MLP_POLICY_KWARGS: dict[str, Any] = dict(
    net_arch=dict(pi=[128, 128], vf=[128, 128]),
    activation_fn=torch.nn.Tanh,
)
"""``policy_kwargs`` for PPO ``"MlpPolicy"``: the paper's MLP (do not mutate; see
:func:`mlp_policy_kwargs`)."""

LSTM_POLICY_KWARGS: dict[str, Any] = dict(
    features_extractor_class=ReLUEmbedding,
    features_extractor_kwargs=dict(features_dim=128),
    share_features_extractor=False,
    lstm_hidden_size=128,
    n_lstm_layers=1,
    shared_lstm=False,
    enable_critic_lstm=True,
    net_arch=dict(pi=[], vf=[]),
)
"""``policy_kwargs`` for RecurrentPPO ``"MlpLstmPolicy"``: the paper's LSTM (do not mutate; see
:func:`lstm_policy_kwargs`)."""


def _width(width: int) -> int:
    if isinstance(width, bool) or int(width) != width or int(width) < 1:
        raise ValueError(f"width must be an integer >= 1, got {width!r}")
    return int(width)


def mlp_policy_kwargs(width: int = 128) -> dict[str, Any]:
    """Return a fresh copy of :data:`MLP_POLICY_KWARGS` that the caller may modify.

    :param width: units of each hidden layer (paper: 128)
    :return: ``policy_kwargs`` for PPO ``"MlpPolicy"``
    """
    kwargs = copy.deepcopy(MLP_POLICY_KWARGS)
    width = _width(width)
    kwargs["net_arch"] = dict(pi=[width, width], vf=[width, width])
    return kwargs


def lstm_policy_kwargs(width: int = 128) -> dict[str, Any]:
    """Return a fresh copy of :data:`LSTM_POLICY_KWARGS` that the caller may modify.

    :param width: units of the embedding and of the LSTM state (paper: 128)
    :return: ``policy_kwargs`` for RecurrentPPO ``"MlpLstmPolicy"``
    """
    kwargs = copy.deepcopy(LSTM_POLICY_KWARGS)
    width = _width(width)
    kwargs["features_extractor_kwargs"] = dict(features_dim=width)
    kwargs["lstm_hidden_size"] = width
    return kwargs
