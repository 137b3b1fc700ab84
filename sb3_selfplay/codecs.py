"""JSON codecs of what rebuilds a policy: gymnasium spaces and SB3 policy kwargs.

Both directions are strict. Encoding refuses what JSON cannot hold faithfully (a class outside
the allowlists, a non-finite kwarg, an unsupported space) with an :class:`EncodingError`.
Decoding never instantiates anything but allowlisted classes and bounds every size it reads
(at most ``2**24`` elements per space), so a hostile description costs nothing; it raises
``ValueError``. Box bounds can be left out of the JSON and kept as arrays (the snapshot format
stores them as tensors); inside JSON, non-finite bounds are the strings ``"inf"``, ``"-inf"``
and ``"nan"`` (strict JSON has no such numbers).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor

from sb3_selfplay.policies import ReLUEmbedding

__all__ = [
    "ACTIVATION_FUNCTIONS",
    "ALLOWED_POLICY_KWARGS",
    "FEATURES_EXTRACTORS",
    "POLICY_CLASSES",
    "EncodingError",
    "box_bounds",
    "flat_size",
    "json_value",
    "policy_class_name",
    "policy_kwargs_from_json",
    "policy_kwargs_to_json",
    "space_from_json",
    "space_to_json",
]

POLICY_CLASSES: dict[str, type[ActorCriticPolicy]] = {
    "ActorCriticPolicy": ActorCriticPolicy,
    "RecurrentActorCriticPolicy": RecurrentActorCriticPolicy,
}
"""Policy classes a snapshot may name: PPO ``"MlpPolicy"`` and RecurrentPPO ``"MlpLstmPolicy"``."""

ACTIVATION_FUNCTIONS: dict[str, type[torch.nn.Module]] = {
    "Tanh": torch.nn.Tanh,
    "ReLU": torch.nn.ReLU,
    "ELU": torch.nn.ELU,
    "LeakyReLU": torch.nn.LeakyReLU,
    "SiLU": torch.nn.SiLU,
    "GELU": torch.nn.GELU,
    "Sigmoid": torch.nn.Sigmoid,
    "Identity": torch.nn.Identity,
}
"""Activation functions a snapshot may name."""

FEATURES_EXTRACTORS: dict[str, type[torch.nn.Module]] = {
    "FlattenExtractor": FlattenExtractor,
    "ReLUEmbedding": ReLUEmbedding,
}
"""Features extractors a snapshot may name."""

_COMMON_KWARGS = frozenset(
    {
        "net_arch",
        "activation_fn",
        "ortho_init",
        "use_sde",
        "log_std_init",
        "full_std",
        "use_expln",
        "squash_output",
        "features_extractor_class",
        "features_extractor_kwargs",
        "share_features_extractor",
        "normalize_images",
    }
)
_RECURRENT_KWARGS = frozenset(
    {"lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm", "lstm_kwargs"}
)
ALLOWED_POLICY_KWARGS: dict[str, frozenset[str]] = {
    "ActorCriticPolicy": _COMMON_KWARGS,
    "RecurrentActorCriticPolicy": _COMMON_KWARGS | _RECURRENT_KWARGS,
}
"""The ``policy_kwargs`` keys a snapshot of each policy class may record."""

_MAX_SPACE_ELEMENTS = 2**24
_SPACE_DTYPES = frozenset(
    {
        "float16",
        "float32",
        "float64",
        "int8",
        "int16",
        "int32",
        "int64",
        "uint8",
        "uint16",
        "uint32",
        "uint64",
        "bool",
    }
)


class EncodingError(ValueError):
    """A value cannot be written as JSON (a class outside the allowlists, a non-finite number,
    an unsupported space)."""


# --------------------------------------------------------------------------------------------
# Spaces


def _encode_floats(values: np.ndarray) -> list[Any]:
    """Flatten an array to a strict-JSON list (non-finite values as strings)."""
    out: list[Any] = []
    for value in np.asarray(values, dtype=np.float64).reshape(-1).tolist():
        if math.isfinite(value):
            out.append(value)
        elif math.isnan(value):
            out.append("nan")
        else:
            out.append("inf" if value > 0 else "-inf")
    return out


def _decode_floats(values: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    """Inverse of :func:`_encode_floats`."""
    if not isinstance(values, list):
        raise ValueError(f"{what} must be a list")
    decoded = []
    for value in values:
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise ValueError(f"{what} holds a non-number {value!r}")
        if isinstance(value, str) and value not in ("inf", "-inf", "nan"):
            raise ValueError(f"{what} holds an invalid string {value!r}")
        decoded.append(float(value))
    array = np.asarray(decoded, dtype=np.float64)
    if array.size != int(np.prod(shape)):
        raise ValueError(f"{what} has {array.size} values for shape {shape}")
    return array.reshape(shape)


def space_to_json(space: spaces.Space, bounds: bool = True) -> dict[str, Any]:
    """Describe a gymnasium space in JSON.

    :param space: a ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary`` space
    :param bounds: include a Box's ``low`` and ``high`` (non-finite values as strings); leave
        them out when they are stored elsewhere (see :func:`box_bounds`)
    :return: a JSON-serializable dict
    :raises EncodingError: for other space types
    """
    if isinstance(space, spaces.Box):
        data: dict[str, Any] = {
            "type": "Box",
            "shape": [int(n) for n in space.shape],
            "dtype": np.dtype(space.dtype).name,
        }
        if bounds:
            data["low"] = _encode_floats(space.low)
            data["high"] = _encode_floats(space.high)
        return data
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.MultiDiscrete):
        return {"type": "MultiDiscrete", "nvec": np.asarray(space.nvec).tolist()}
    if isinstance(space, spaces.MultiBinary):
        return {"type": "MultiBinary", "n": np.asarray(space.n).tolist()}
    raise EncodingError(
        f"cannot store a space of type {type(space).__name__}: "
        "only Box, Discrete, MultiDiscrete and MultiBinary are supported"
    )


def _space_dims(values: Any, what: str) -> tuple[int, ...]:
    """A list of dimensions, each an int in ``[0, _MAX_SPACE_ELEMENTS]``, of bounded product."""
    if not isinstance(values, list):
        raise ValueError(f"{what} must be a list of integers")
    dims = []
    for value in values:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{what} must hold integers, got {value!r}")
        if not 0 <= value <= _MAX_SPACE_ELEMENTS:
            raise ValueError(f"{what} entry {value} is out of [0, {_MAX_SPACE_ELEMENTS}]")
        dims.append(value)
    if math.prod(dims) > _MAX_SPACE_ELEMENTS:
        raise ValueError(f"{what} {dims} has more than {_MAX_SPACE_ELEMENTS} elements")
    return tuple(dims)


def _space_int(value: Any, what: str, low: int, high: int) -> int:
    """An integer space parameter in ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{what} must be an integer in [{low}, {high}], got {value!r}")
    return value


def box_bounds(space: spaces.Box) -> tuple[np.ndarray, np.ndarray]:
    """A Box's bounds as float64 arrays (what :func:`space_from_json` takes as ``bounds``).

    :param space: the Box
    :return: ``(low, high)``, infinities included
    """
    return (
        np.asarray(space.low, dtype=np.float64).copy(),
        np.asarray(space.high, dtype=np.float64).copy(),
    )


def space_from_json(data: Any, bounds: tuple[np.ndarray, np.ndarray] | None = None) -> spaces.Space:
    """Rebuild a space described by :func:`space_to_json`.

    Sizes are bounded (at most ``2**24`` elements) so that a hostile description costs nothing.

    :param data: the JSON description
    :param bounds: a Box's ``(low, high)`` when the description leaves them out
    :return: the gymnasium space
    :raises ValueError: if the description is invalid
    """
    if not isinstance(data, dict):
        raise ValueError("a space description must be a JSON object")
    kind = data.get("type")
    if kind == "Box":
        shape = _space_dims(data["shape"], "Box shape")
        if data["dtype"] not in _SPACE_DTYPES:
            raise ValueError(f"Box dtype {data['dtype']!r} is not one of {sorted(_SPACE_DTYPES)}")
        dtype = np.dtype(data["dtype"])
        if "low" in data or "high" in data or bounds is None:
            low = _decode_floats(data["low"], shape, "Box low")
            high = _decode_floats(data["high"], shape, "Box high")
        else:
            low, high = (np.asarray(b, dtype=np.float64) for b in bounds)
            if low.shape != shape or high.shape != shape:
                raise ValueError(
                    f"Box bounds have shapes {low.shape} and {high.shape}, expected {shape}"
                )
        return spaces.Box(low=low.astype(dtype), high=high.astype(dtype), shape=shape, dtype=dtype)
    if kind == "Discrete":
        n = _space_int(data["n"], "Discrete n", 1, _MAX_SPACE_ELEMENTS)
        start = _space_int(data.get("start", 0), "Discrete start", -(2**62), 2**62)
        return spaces.Discrete(n, start=start)
    if kind == "MultiDiscrete":
        nvec = data["nvec"]
        flat = nvec if isinstance(nvec, list) and all(isinstance(v, int) for v in nvec) else None
        if flat is None:
            raise ValueError("MultiDiscrete nvec must be a flat list of integers")
        for value in _space_dims(flat, "MultiDiscrete nvec"):
            if value < 1:
                raise ValueError(f"MultiDiscrete nvec entries must be >= 1, got {value}")
        if sum(flat) > _MAX_SPACE_ELEMENTS:
            raise ValueError(f"MultiDiscrete nvec sums to more than {_MAX_SPACE_ELEMENTS}")
        return spaces.MultiDiscrete(np.asarray(flat, dtype=np.int64))
    if kind == "MultiBinary":
        n = data["n"]
        if isinstance(n, list):
            return spaces.MultiBinary(list(_space_dims(n, "MultiBinary n")))
        return spaces.MultiBinary(_space_int(n, "MultiBinary n", 1, _MAX_SPACE_ELEMENTS))
    raise ValueError(f"unknown space type {kind!r}")


def flat_size(space: spaces.Space) -> int:
    """How many numbers SB3 feeds a network for one value of ``space`` (one-hot for discrete).

    :param space: a ``Box``, ``Discrete``, ``MultiDiscrete`` or ``MultiBinary`` space
    :return: the flattened size
    """
    if isinstance(space, spaces.Discrete):
        return int(space.n)
    if isinstance(space, spaces.MultiDiscrete):
        return int(np.sum(space.nvec))
    return math.prod(int(n) for n in (space.shape or ()))


# --------------------------------------------------------------------------------------------
# Policy kwargs


def json_value(value: Any, where: str) -> Any:
    """Return ``value`` in plain JSON form, or raise naming what cannot be stored."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(float(value)):
            raise EncodingError(f"cannot store non-finite policy kwarg {where}={value!r}")
        return float(value)
    if isinstance(value, (list, tuple)):
        return [json_value(item, f"{where}[{i}]") for i, item in enumerate(value)]
    if isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise EncodingError(f"cannot store policy kwarg {where}: key {key!r} is not a str")
            out[key] = json_value(item, f"{where}.{key}")
        return out
    raise EncodingError(
        f"cannot store policy kwarg {where}={value!r} (type {type(value).__name__}): "
        "only JSON values (numbers, strings, bools, lists, dicts) are supported"
    )


def _name_in(cls: Any, allowlist: Mapping[str, type], what: str) -> str:
    """The allowlisted name of ``cls`` (exact class identity)."""
    for key, allowed in allowlist.items():
        if cls is allowed:
            return key
    raise EncodingError(
        f"cannot store {what}={getattr(cls, '__name__', cls)!r}: not in the allowlist "
        f"{sorted(allowlist)}"
    )


def policy_class_name(policy: torch.nn.Module) -> str:
    """The allowlisted name of the policy's exact class."""
    return _name_in(type(policy), POLICY_CLASSES, "policy class")


def policy_kwargs_to_json(policy: ActorCriticPolicy) -> dict[str, Any]:
    """The constructor kwargs that rebuild ``policy``, in JSON form.

    The optimizer is not stored: a snapshot is for inference, its rebuilt policy gets SB3's
    default optimizer.

    :param policy: an ``ActorCriticPolicy`` or ``RecurrentActorCriticPolicy``
    :return: kwargs with classes replaced by allowlisted names
    :raises EncodingError: if something cannot be represented
    """
    class_name = policy_class_name(policy)
    kwargs: dict[str, Any] = {
        "net_arch": json_value(policy.net_arch, "net_arch"),
        "activation_fn": _name_in(policy.activation_fn, ACTIVATION_FUNCTIONS, "activation_fn"),
        "ortho_init": bool(policy.ortho_init),
        "use_sde": bool(policy.use_sde),
        "log_std_init": json_value(float(policy.log_std_init), "log_std_init"),
        "features_extractor_class": _name_in(
            policy.features_extractor_class, FEATURES_EXTRACTORS, "features_extractor_class"
        ),
        "features_extractor_kwargs": json_value(
            dict(policy.features_extractor_kwargs or {}), "features_extractor_kwargs"
        ),
        "share_features_extractor": bool(policy.share_features_extractor),
        "normalize_images": bool(policy.normalize_images),
    }
    if policy.dist_kwargs:
        for key in ("full_std", "use_expln", "squash_output"):
            if key in policy.dist_kwargs:
                kwargs[key] = bool(policy.dist_kwargs[key])
    if class_name == "RecurrentActorCriticPolicy":
        lstm = policy.lstm_actor
        kwargs.update(
            lstm_hidden_size=int(lstm.hidden_size),
            n_lstm_layers=int(lstm.num_layers),
            shared_lstm=bool(policy.shared_lstm),
            enable_critic_lstm=bool(policy.enable_critic_lstm),
            lstm_kwargs=json_value(dict(policy.lstm_kwargs or {}), "lstm_kwargs"),
        )
    return kwargs


def policy_kwargs_from_json(class_name: str, data: Any) -> dict[str, Any]:
    """Turn stored kwargs back into constructor kwargs (names -> allowlisted classes).

    :param class_name: key of :data:`POLICY_CLASSES`
    :param data: the JSON kwargs
    :return: constructor kwargs
    :raises ValueError: on unknown keys or names
    """
    if not isinstance(data, dict):
        raise ValueError("policy_kwargs must be a JSON object")
    unknown = sorted(set(data) - ALLOWED_POLICY_KWARGS[class_name])
    if unknown:
        raise ValueError(f"unknown policy kwargs {unknown} for {class_name}")
    kwargs = dict(data)
    if "activation_fn" in kwargs:
        name = kwargs["activation_fn"]
        if name not in ACTIVATION_FUNCTIONS:
            raise ValueError(
                f"activation_fn {name!r} is not in the allowlist {sorted(ACTIVATION_FUNCTIONS)}"
            )
        kwargs["activation_fn"] = ACTIVATION_FUNCTIONS[name]
    if "features_extractor_class" in kwargs:
        name = kwargs["features_extractor_class"]
        if name not in FEATURES_EXTRACTORS:
            raise ValueError(
                f"features_extractor_class {name!r} is not in the allowlist "
                f"{sorted(FEATURES_EXTRACTORS)}"
            )
        kwargs["features_extractor_class"] = FEATURES_EXTRACTORS[name]
    return kwargs
