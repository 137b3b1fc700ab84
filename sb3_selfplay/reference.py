"""Loader and numpy player for the agents released with Bansal et al. (2018).

The paper "Emergent Complexity via Multi-Agent Competition" released its trained policies
(openai/multiagent-competition, ``gym-compete/agent-zoo/``) as pickles of ONE flat float32 numpy
vector each: every TensorFlow variable of the policy scope, concatenated in creation order. This
module reads such a file without trusting it (a restricted unpickler that admits nothing but
numpy's array reconstruction), splits the vector into named tensors, and wraps them in a small
player with a numpy-only forward pass:

* :class:`ReferenceMLPPolicy` -- two tanh layers of 64 units (value and policy towers);
* :class:`ReferenceLSTMPolicy` -- a 128-unit ReLU layer followed by TensorFlow 1.1's
  ``BasicLSTMCell(128)`` (gates ``i, j, f, o``, forget bias ``+1``), then a linear head.

Both players expose ``act(obs)`` (one raw observation, keeps the LSTM state between calls until
:meth:`ReferencePolicy.reset`) and an SB3-style ``predict(observation, state, episode_start,
deterministic)`` that is stateless and batched, so a player can stand in for an SB3 model.

The parameter files are not shipped with this package; point :func:`load_reference_agent` at your
own copy. The module is self-contained: it imports nothing from ``sb3_selfplay``.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np

__all__ = [
    "LSTM_UNITS",
    "MLP_UNITS",
    "REFERENCE_GAMES",
    "ZOO_FILES",
    "ReferenceFormatError",
    "ReferenceGame",
    "ReferenceLSTMPolicy",
    "ReferenceMLPPolicy",
    "ReferencePolicy",
    "decode_lstm",
    "decode_mlp",
    "decode_parameters",
    "expected_length",
    "load_parameter_vector",
    "load_reference_agent",
    "lstm_cell_step",
    "lstm_layout",
    "mlp_layout",
]

#: Hidden width of the released MLP policies (the paper says 128; the files say 64).
MLP_UNITS = 64
#: Width of the fully connected layer and of the LSTM cell of the released LSTM policies.
LSTM_UNITS = 128
#: Clip range of the normalized observation, as in the original code.
OBS_CLIP = 5.0
#: Floor of the variance of the running-mean-std filters, as in the original code.
VAR_FLOOR = 1e-2

Architecture = Literal["mlp", "lstm"]
Layout = list[tuple[str, tuple[int, ...]]]


class ReferenceFormatError(ValueError):
    """A parameter file is not what a released agent's file must be (unsafe, or wrong shape)."""


class ReferenceGame(NamedTuple):
    """Dimensions and network kind of the agents released for one game.

    :param obs_dim: length of one observation vector.
    :param act_dim: length of one action vector.
    :param architecture: ``"mlp"`` or ``"lstm"``.
    :param action_bound: actions are clipped to ``[-action_bound, action_bound]``.
    """

    obs_dim: int
    act_dim: int
    architecture: Architecture
    action_bound: float


#: Game name -> (obs_dim, act_dim, architecture, action_bound) of its released agents.
REFERENCE_GAMES: dict[str, ReferenceGame] = {
    "run-to-goal-ants": ReferenceGame(122, 8, "mlp", 1.0),
    "run-to-goal-humans": ReferenceGame(380, 17, "mlp", 0.4),
    "you-shall-not-pass": ReferenceGame(380, 17, "mlp", 0.4),
    "sumo-ants": ReferenceGame(137, 8, "lstm", 1.0),
    "sumo-humans": ReferenceGame(395, 17, "lstm", 0.4),
    "kick-and-defend": ReferenceGame(384, 17, "lstm", 0.4),
}


def _zoo_files() -> dict[str, tuple[str, int | None]]:
    """Build :data:`ZOO_FILES` (the released file names, their game and seat)."""
    files: dict[str, tuple[str, int | None]] = {
        "agent-zoo_run-to-goal_ants_agent1_parameters-v1.pkl": ("run-to-goal-ants", 0),
        "agent-zoo_run-to-goal_ants_agent2_parameters-v1.pkl": ("run-to-goal-ants", 1),
        "agent-zoo_run-to-goal_humans_agent1_parameters-v1.pkl": ("run-to-goal-humans", 0),
        "agent-zoo_run-to-goal_humans_agent2_parameters-v1.pkl": ("run-to-goal-humans", 1),
        # (sic) the released blocker file has no dot before "pkl".
        "agent-zoo_you-shall-not-pass_agent1_parameters-v1pkl": ("you-shall-not-pass", 0),
        "agent-zoo_you-shall-not-pass_agent2_parameters-v1.pkl": ("you-shall-not-pass", 1),
    }
    for version in range(1, 5):
        files[f"agent-zoo_sumo_ants_agent_parameters-v{version}.pkl"] = ("sumo-ants", None)
    for version in range(1, 4):
        files[f"agent-zoo_sumo_humans_agent_parameters-v{version}.pkl"] = ("sumo-humans", None)
    for version in range(1, 4):
        files[f"agent-zoo_kick-and-defend_kicker_agent1_parameters-v{version}.pkl"] = (
            "kick-and-defend",
            0,
        )
        files[f"agent-zoo_kick-and-defend_defender_agent2_parameters-v{version}.pkl"] = (
            "kick-and-defend",
            1,
        )
    return files


#: Released file name -> (game, seat). Seat 0/1 is the agent index the file was trained to play;
#: ``None`` means either seat (the symmetric Sumo agents).
ZOO_FILES: dict[str, tuple[str, int | None]] = _zoo_files()


# --------------------------------------------------------------------------------------------
# Reading the file
# --------------------------------------------------------------------------------------------


def _array_reconstruct() -> Any:
    """Return numpy's ``multiarray._reconstruct`` without touching the deprecated ``numpy.core``."""
    try:
        from numpy._core import multiarray  # numpy >= 2
    except ImportError:  # pragma: no cover - numpy 1.x
        from numpy.core import multiarray  # type: ignore[no-redef]
    return multiarray._reconstruct


#: Size of the largest released parameter file (``sumo_humans``, 1,470,869 bytes): no array a
#: genuine file holds can be bigger, so none is materialised beyond it.
MAX_PARAMETER_BYTES = 1_470_869


class _UncallableNdarray(np.ndarray):
    """What the name ``numpy.ndarray`` resolves to in a parameter pickle.

    A genuine file only passes the class to ``_reconstruct``; calling it (``ndarray(shape,
    dtype, buffer, offset, strides)``) would build any view of a few bytes, e.g. a zero-stride
    vector of 5e8 elements from a 66-byte file, so it is refused.
    """

    def __new__(cls, *args: Any, **kwargs: Any) -> np.ndarray:
        raise ReferenceFormatError(
            "refused to call numpy.ndarray(...): a reference parameter file may only pickle an "
            "array through numpy's _reconstruct"
        )


class _ArrayOnlyUnpickler(pickle.Unpickler):
    """An unpickler that resolves only the globals needed to rebuild a plain numpy array.

    Globals are resolved from a fixed table, never imported by name, so no module named in the
    file is imported and no callable other than numpy's array reconstruction can be reached.

    :param file: binary file object to read the pickle from.
    :param source: file name used in error messages.
    """

    def __init__(self, file: Any, source: str) -> None:
        super().__init__(file, encoding="latin1")
        self._source = source
        reconstruct = _array_reconstruct()

        def guarded_reconstruct(cls: Any, shape: Any, dtype: Any) -> np.ndarray:
            # numpy pickles an array as _reconstruct(ndarray, (0,), b'b') followed by a
            # __setstate__ that must carry every byte of the data, so this costs nothing
            if cls is not _UncallableNdarray or tuple(shape) != (0,):
                raise ReferenceFormatError(
                    f"{source}: refused numpy._reconstruct({cls!r}, {shape!r}): only an empty "
                    "ndarray is rebuilt before its data is set"
                )
            return reconstruct(np.ndarray, (0,), dtype)

        self._allowed: dict[tuple[str, str], Any] = {
            ("numpy.core.multiarray", "_reconstruct"): guarded_reconstruct,
            ("numpy._core.multiarray", "_reconstruct"): guarded_reconstruct,
            ("numpy", "ndarray"): _UncallableNdarray,
            ("numpy", "dtype"): np.dtype,
        }

    def find_class(self, module: str, name: str) -> Any:
        """Resolve a global if it is one of numpy's array-reconstruction names, else refuse it.

        :param module: module named by the pickle.
        :param name: attribute of that module named by the pickle.
        :return: the admitted object.
        :raises ReferenceFormatError: for any other global.
        """
        try:
            return self._allowed[(module, name)]
        except KeyError:
            raise ReferenceFormatError(
                f"{self._source}: refused to unpickle global '{module}.{name}'; a reference "
                "parameter file may only contain a numpy array (admitted: "
                + ", ".join(sorted(f"{m}.{n}" for m, n in self._allowed))
                + ")"
            ) from None


def load_parameter_vector(path: str | os.PathLike[str]) -> np.ndarray:
    """Read one released parameter file: a pickle of a single flat float32 numpy vector.

    The pickle is read with a restricted unpickler that admits only numpy's array reconstruction
    (``numpy.core.multiarray._reconstruct`` / ``numpy._core.multiarray._reconstruct``,
    ``numpy.ndarray``, ``numpy.dtype``) and ``encoding="latin1"``. The released files are
    protocol-3 pickles; protocol 2 and 5 pickles written by Python 3 need other globals
    (``_codecs.encode``, ``numpy._core.numeric._frombuffer``) and are refused.

    :param path: the ``.pkl`` file.
    :return: the 1-D float32 vector (a fresh, writeable array).
    :raises FileNotFoundError: if ``path`` does not exist.
    :raises ReferenceFormatError: if the file refers to any other global, is not a valid pickle,
        does not hold a 1-D float32 numpy array, holds one larger than any released file
        (:data:`MAX_PARAMETER_BYTES`) or holds NaN or infinite values.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "reference parameter file not found", str(path))
    size = path.stat().st_size
    if size > 2 * MAX_PARAMETER_BYTES:
        raise ReferenceFormatError(
            f"{path}: {size} bytes is far larger than any released parameter file "
            f"({MAX_PARAMETER_BYTES} bytes)"
        )
    with path.open("rb") as handle:
        try:
            obj = _ArrayOnlyUnpickler(handle, str(path)).load()
        except ReferenceFormatError as exc:
            if str(path) in str(exc):
                raise
            raise ReferenceFormatError(f"{path}: {exc}") from None
        except Exception as exc:  # any malformed pickle: EOF, bad opcode, bad array state...
            raise ReferenceFormatError(
                f"{path}: not a readable parameter pickle ({type(exc).__name__}: {exc})"
            ) from exc
    if type(obj) is not np.ndarray:
        raise ReferenceFormatError(
            f"{path}: expected a pickled numpy array, found {type(obj).__name__}"
        )
    if obj.dtype != np.float32:
        raise ReferenceFormatError(
            f"{path}: expected a float32 parameter vector, found dtype {obj.dtype}"
        )
    if obj.ndim != 1:
        raise ReferenceFormatError(
            f"{path}: expected a 1-D parameter vector, found shape {obj.shape}"
        )
    # bounded whatever the strides say, before anything is copied
    if obj.size * obj.itemsize > MAX_PARAMETER_BYTES:
        raise ReferenceFormatError(
            f"{path}: a parameter vector of {obj.size} values is larger than any released agent "
            f"({MAX_PARAMETER_BYTES} bytes)"
        )
    vector = np.array(obj, dtype=np.float32, copy=True)
    bad = int(np.count_nonzero(~np.isfinite(vector)))
    if bad:
        raise ReferenceFormatError(
            f"{path}: the parameter vector holds {bad} NaN or infinite values of {vector.size}"
        )
    return vector


# --------------------------------------------------------------------------------------------
# Splitting the vector
# --------------------------------------------------------------------------------------------


def _filter_layout(obs_dim: int) -> Layout:
    """Tensors of the two running-mean-std filters that open every file.

    :param obs_dim: observation length ``D``.
    :return: ``(name, shape)`` pairs: returns filter (3 scalars), observation filter (D, D, 1).
    """
    return [
        ("ret_rms/sum", ()),
        ("ret_rms/sumsq", ()),
        ("ret_rms/count", ()),
        ("ob_rms/sum", (obs_dim,)),
        ("ob_rms/sumsq", (obs_dim,)),
        ("ob_rms/count", ()),
    ]


def mlp_layout(obs_dim: int, act_dim: int) -> Layout:
    """Order and shapes of the tensors in a released MLP file.

    Total ``130·D + 66·A + 8517`` floats.

    :param obs_dim: observation length ``D``.
    :param act_dim: action length ``A``.
    :return: ``(name, shape)`` pairs in file order.
    """
    h = MLP_UNITS
    return _filter_layout(obs_dim) + [
        ("vffc1/w", (obs_dim, h)),
        ("vffc1/b", (h,)),
        ("vffc2/w", (h, h)),
        ("vffc2/b", (h,)),
        ("vffinal/w", (h, 1)),
        ("vffinal/b", (1,)),
        ("polfc1/w", (obs_dim, h)),
        ("polfc1/b", (h,)),
        ("polfc2/w", (h, h)),
        ("polfc2/b", (h,)),
        ("polfinal/w", (h, act_dim)),
        ("polfinal/b", (act_dim,)),
        ("logstd", (1, act_dim)),
    ]


def lstm_layout(obs_dim: int, act_dim: int) -> Layout:
    """Order and shapes of the tensors in a released LSTM file.

    Total ``258·D + 130·A + 263557`` floats.

    :param obs_dim: observation length ``D``.
    :param act_dim: action length ``A``.
    :return: ``(name, shape)`` pairs in file order.
    """
    h = LSTM_UNITS
    layout = _filter_layout(obs_dim)
    for branch, out_dim in (("value", 1), ("policy", act_dim)):
        layout += [
            (f"{branch}/fc/w", (obs_dim, h)),
            (f"{branch}/fc/b", (h,)),
            (f"{branch}/lstm/w", (2 * h, 4 * h)),
            (f"{branch}/lstm/b", (4 * h,)),
            (f"{branch}/out/w", (h, out_dim)),
            (f"{branch}/out/b", (out_dim,)),
        ]
    return layout + [("logstd", (1, act_dim))]


_LAYOUTS = {"mlp": mlp_layout, "lstm": lstm_layout}


def _layout(architecture: str, obs_dim: int, act_dim: int) -> Layout:
    """Dispatch to :func:`mlp_layout` or :func:`lstm_layout`.

    :param architecture: ``"mlp"`` or ``"lstm"``.
    :param obs_dim: observation length.
    :param act_dim: action length.
    :return: the layout.
    :raises ValueError: for an unknown architecture.
    """
    try:
        return _LAYOUTS[architecture](obs_dim, act_dim)
    except KeyError:
        raise ValueError(
            f"unknown architecture {architecture!r}; expected one of {sorted(_LAYOUTS)}"
        ) from None


def _size(shape: tuple[int, ...]) -> int:
    """Number of floats in a tensor of this shape.

    :param shape: tensor shape (``()`` for a scalar).
    :return: product of the dimensions.
    """
    return int(np.prod(shape, dtype=np.int64))


def expected_length(architecture: str, obs_dim: int, act_dim: int) -> int:
    """Length of the flat vector of a released agent with these dimensions.

    :param architecture: ``"mlp"`` or ``"lstm"``.
    :param obs_dim: observation length.
    :param act_dim: action length.
    :return: total number of floats.
    """
    return sum(_size(shape) for _, shape in _layout(architecture, obs_dim, act_dim))


def decode_parameters(
    vector: np.ndarray,
    architecture: str,
    obs_dim: int,
    act_dim: int,
    source: str = "<vector>",
) -> dict[str, np.ndarray]:
    """Split a flat parameter vector into named tensors, consuming every float.

    :param vector: the 1-D vector from :func:`load_parameter_vector`.
    :param architecture: ``"mlp"`` or ``"lstm"``.
    :param obs_dim: observation length ``D``.
    :param act_dim: action length ``A``.
    :param source: name of the vector's origin, used in error messages.
    :return: tensor name -> array (copies, float32; scalars have shape ``()``), in file order.
    :raises ReferenceFormatError: if the vector is not 1-D or its length is not exactly the
        layout's total.
    """
    vector = np.asarray(vector)
    if vector.ndim != 1:
        raise ReferenceFormatError(
            f"{source}: expected a 1-D parameter vector, found shape {vector.shape}"
        )
    layout = _layout(architecture, obs_dim, act_dim)
    total = sum(_size(shape) for _, shape in layout)
    if vector.size != total:
        raise ReferenceFormatError(
            f"{source}: parameter vector has length {vector.size}, but a {architecture} agent "
            f"with obs dim {obs_dim} and act dim {act_dim} needs exactly {total} floats"
        )
    tensors: dict[str, np.ndarray] = {}
    offset = 0
    for name, shape in layout:
        size = _size(shape)
        tensors[name] = vector[offset : offset + size].astype(np.float32).reshape(shape)
        offset += size
    assert offset == vector.size
    return tensors


def decode_mlp(
    vector: np.ndarray, obs_dim: int, act_dim: int, source: str = "<vector>"
) -> dict[str, np.ndarray]:
    """Split a released MLP vector (see :func:`mlp_layout`) into named tensors.

    :param vector: the flat vector.
    :param obs_dim: observation length.
    :param act_dim: action length.
    :param source: name used in error messages.
    :return: tensor name -> array.
    :raises ReferenceFormatError: if the length is not ``130·D + 66·A + 8517``.
    """
    return decode_parameters(vector, "mlp", obs_dim, act_dim, source)


def decode_lstm(
    vector: np.ndarray, obs_dim: int, act_dim: int, source: str = "<vector>"
) -> dict[str, np.ndarray]:
    """Split a released LSTM vector (see :func:`lstm_layout`) into named tensors.

    :param vector: the flat vector.
    :param obs_dim: observation length.
    :param act_dim: action length.
    :param source: name used in error messages.
    :return: tensor name -> array.
    :raises ReferenceFormatError: if the length is not ``258·D + 130·A + 263557``.
    """
    return decode_parameters(vector, "lstm", obs_dim, act_dim, source)


def _fitting_layouts(length: int) -> list[tuple[str, int, int]]:
    """Layouts of the known action sizes that a vector of this length fits.

    :param length: vector length.
    :return: ``(architecture, obs_dim, act_dim)`` triples with a positive integer obs dim.
    """
    fits = []
    for architecture in _LAYOUTS:
        for act_dim in sorted({g.act_dim for g in REFERENCE_GAMES.values()}):
            base = expected_length(architecture, 0, act_dim)
            per_obs = expected_length(architecture, 1, act_dim) - base
            rest = length - base
            if rest > 0 and rest % per_obs == 0:
                fits.append((architecture, rest // per_obs, act_dim))
    return fits


# --------------------------------------------------------------------------------------------
# Players
# --------------------------------------------------------------------------------------------


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """Numerically stable logistic function.

    :param x: input.
    :return: ``1 / (1 + exp(-x))``.
    """
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _filter_stats(total: np.ndarray, sumsq: np.ndarray, count: np.ndarray) -> tuple[Any, Any]:
    """Mean and std of a running-mean-std filter, as the original code computes them.

    :param total: running sum.
    :param sumsq: running sum of squares.
    :param count: number of samples.
    :return: ``(mean, std)`` with ``std = sqrt(max(sumsq/count - mean², 1e-2))`` (float64).
    """
    count = np.float64(count)
    mean = np.asarray(total, dtype=np.float64) / count
    var = np.asarray(sumsq, dtype=np.float64) / count - np.square(mean)
    return mean, np.sqrt(np.maximum(var, VAR_FLOOR))


def lstm_cell_step(
    x: np.ndarray, h: np.ndarray, c: np.ndarray, weight: np.ndarray, bias: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One step of TensorFlow 1.1's ``BasicLSTMCell`` (forget bias 1.0, tanh activation).

    ``z = [x, h] @ W + b`` split into gates ``(i, j, f, o)``;
    ``c' = c·σ(f + 1) + σ(i)·tanh(j)``; ``h' = tanh(c')·σ(o)``.

    :param x: inputs, shape ``(n, in_dim)``.
    :param h: hidden state, shape ``(n, units)``.
    :param c: cell state, shape ``(n, units)``.
    :param weight: kernel, shape ``(in_dim + units, 4·units)``.
    :param bias: bias, shape ``(4·units,)``.
    :return: ``(h', c')``.
    """
    z = np.concatenate([x, h], axis=-1) @ weight + bias
    i, j, f, o = np.split(z, 4, axis=-1)
    c_new = c * _sigmoid(f + 1.0) + _sigmoid(i) * np.tanh(j)
    h_new = np.tanh(c_new) * _sigmoid(o)
    return h_new, c_new


class ReferencePolicy:
    """Common part of the released players: filter, clipping, SB3-style ``predict``.

    The forward pass is numpy-only and runs in float64; actions are returned as float32.

    :param params: tensors from :func:`decode_parameters` for this architecture.
    :param observation_dim: observation length ``D``.
    :param action_dim: action length ``A``.
    :param action_bound: actions are clipped to ``[-action_bound, action_bound]``.
    :param name: a label (e.g. the file stem).
    :param game: the game the agent was released for, if known.
    :param seat: the seat (agent index 0 or 1) the agent plays, ``None`` if either/unknown.
    """

    architecture: ClassVar[str] = ""

    def __init__(
        self,
        params: dict[str, np.ndarray],
        observation_dim: int,
        action_dim: int,
        action_bound: float,
        name: str = "",
        game: str | None = None,
        seat: int | None = None,
    ) -> None:
        expected = dict(_layout(self.architecture, observation_dim, action_dim))
        if set(params) != set(expected):
            missing = sorted(set(expected) - set(params))
            extra = sorted(set(params) - set(expected))
            raise ReferenceFormatError(
                f"{name or 'parameters'}: tensors do not match the {self.architecture} layout "
                f"(missing {missing}, unexpected {extra})"
            )
        for key, shape in expected.items():
            if tuple(np.shape(params[key])) != shape:
                raise ReferenceFormatError(
                    f"{name or 'parameters'}: tensor {key!r} has shape "
                    f"{tuple(np.shape(params[key]))}, expected {shape}"
                )
        if float(params["ob_rms/count"]) <= 0.0:
            raise ReferenceFormatError(
                f"{name or 'parameters'}: observation filter count must be positive, found "
                f"{float(params['ob_rms/count'])}"
            )
        _check_seat(seat)
        self.params = {k: np.asarray(v, dtype=np.float32) for k, v in params.items()}
        self._w = {k: v.astype(np.float64) for k, v in self.params.items()}
        self.observation_dim = int(observation_dim)
        self.action_dim = int(action_dim)
        self.action_bound = float(action_bound)
        self.name = name
        self.game = game
        self.seat = seat
        self.obs_mean, self.obs_std = _filter_stats(
            self.params["ob_rms/sum"], self.params["ob_rms/sumsq"], self.params["ob_rms/count"]
        )
        self.ret_mean, self.ret_std = _filter_stats(
            self.params["ret_rms/sum"], self.params["ret_rms/sumsq"], self.params["ret_rms/count"]
        )
        self.reset()

    def __repr__(self) -> str:
        """Short description.

        :return: class name with name, game, seat and dimensions.
        """
        return (
            f"{type(self).__name__}(name={self.name!r}, game={self.game!r}, seat={self.seat}, "
            f"obs={self.observation_dim}, act={self.action_dim})"
        )

    @property
    def num_parameters(self) -> int:
        """Total number of floats in the decoded tensors (equals the file's vector length)."""
        return sum(int(v.size) for v in self.params.values())

    @property
    def observation_space(self) -> Any:
        """A ``gymnasium.spaces.Box`` of shape ``(D,)`` (unbounded), for SB3-style callers."""
        from gymnasium import spaces

        return spaces.Box(-np.inf, np.inf, (self.observation_dim,), np.float32)

    @property
    def action_space(self) -> Any:
        """A ``gymnasium.spaces.Box`` of shape ``(A,)`` bounded by ``±action_bound``."""
        from gymnasium import spaces

        bound = self.action_bound
        return spaces.Box(-bound, bound, (self.action_dim,), np.float32)

    def reset(self) -> None:
        """Forget any recurrent state kept by :meth:`act` (no-op for the MLP)."""

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """Apply the observation filter: ``clip((obs - mean) / std, -5, 5)``.

        :param obs: raw observation(s), shape ``(..., D)``.
        :return: normalized observation(s), float64.
        """
        obs = np.asarray(obs, dtype=np.float64)
        return np.clip((obs - self.obs_mean) / self.obs_std, -OBS_CLIP, OBS_CLIP)

    def _check_obs(self, obs: np.ndarray, batched_ok: bool) -> np.ndarray:
        """Validate an observation's shape.

        :param obs: observation, shape ``(D,)`` or (if ``batched_ok``) ``(n, D)``.
        :param batched_ok: whether a batch is allowed.
        :return: the observation as a float64 array.
        :raises ValueError: on a wrong shape.
        """
        obs = np.asarray(obs, dtype=np.float64)
        ok = obs.shape == (self.observation_dim,) or (
            batched_ok and obs.ndim == 2 and obs.shape[1] == self.observation_dim
        )
        if not ok:
            expected = f"({self.observation_dim},)" + (
                f" or (n, {self.observation_dim})" if batched_ok else ""
            )
            raise ValueError(
                f"{self.name or type(self).__name__}: observation has shape {obs.shape}, "
                f"expected {expected}"
            )
        return obs

    def _clip_action(self, mean: np.ndarray) -> np.ndarray:
        """Clip the Gaussian mean to the action bounds and cast to float32.

        :param mean: action mean(s).
        :return: clipped float32 action(s).
        """
        return np.clip(mean, -self.action_bound, self.action_bound).astype(np.float32)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action (Gaussian mean, clipped) for one raw observation.

        :param obs: raw (unnormalized) observation, shape ``(D,)``.
        :return: action, float32, shape ``(A,)``.
        """
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | Sequence[bool] | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3-style prediction; does not touch the state kept by :meth:`act`.

        :param observation: raw observation ``(D,)`` or batch ``(n, D)``.
        :param state: recurrent state returned by the previous call (``None`` to start fresh).
        :param episode_start: per-row flags; a flagged row's state is zeroed before the step.
        :param deterministic: only deterministic play (the Gaussian mean) is supported; the flag
            is accepted for SB3 compatibility and a stochastic request is refused.
        :return: ``(action, state)``; action has shape ``(A,)`` or ``(n, A)``.
        """
        raise NotImplementedError

    def value(self, obs: np.ndarray) -> np.ndarray:
        """Value estimate (denormalized with the returns filter) for raw observation(s).

        :param obs: raw observation(s).
        :return: value(s).
        """
        raise NotImplementedError


def _refuse_stochastic(deterministic: bool) -> None:
    """Reject ``deterministic=False``: the released players are used as fixed opponents.

    :param deterministic: SB3's flag.
    :raises NotImplementedError: when stochastic actions are requested.
    """
    if not deterministic:
        raise NotImplementedError(
            "reference players only support deterministic=True (the Gaussian mean)"
        )


class ReferenceMLPPolicy(ReferencePolicy):
    """Released MLP agent: ``tanh(fc 64) -> tanh(fc 64) -> linear``, separate value tower.

    See :class:`ReferencePolicy` for the parameters.
    """

    architecture: ClassVar[str] = "mlp"

    def _tower(self, x: np.ndarray, prefix: str, last: str) -> np.ndarray:
        """Run one tower on normalized observations.

        :param x: normalized observations ``(..., D)``.
        :param prefix: ``"pol"`` or ``"vf"``.
        :param last: name of the final layer (``"polfinal"`` / ``"vffinal"``).
        :return: tower output.
        """
        w = self._w
        x = np.tanh(x @ w[f"{prefix}fc1/w"] + w[f"{prefix}fc1/b"])
        x = np.tanh(x @ w[f"{prefix}fc2/w"] + w[f"{prefix}fc2/b"])
        return x @ w[f"{last}/w"] + w[f"{last}/b"]

    def action_mean(self, obs: np.ndarray) -> np.ndarray:
        """Unclipped Gaussian mean for raw observation(s).

        :param obs: raw observation(s) ``(..., D)``.
        :return: mean(s) ``(..., A)``, float64.
        """
        return self._tower(self.normalize(obs), "pol", "polfinal")

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action for one raw observation.

        :param obs: raw observation, shape ``(D,)``.
        :return: action, float32, shape ``(A,)``, within ``±action_bound``.
        """
        obs = self._check_obs(obs, batched_ok=False)
        return self._clip_action(self.action_mean(obs))

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | Sequence[bool] | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """SB3-style prediction (stateless network).

        :param observation: raw observation ``(D,)`` or batch ``(n, D)``.
        :param state: ignored.
        :param episode_start: ignored.
        :param deterministic: must be true.
        :return: ``(action, None)``.
        """
        _refuse_stochastic(deterministic)
        obs = self._check_obs(observation, batched_ok=True)
        return self._clip_action(self.action_mean(obs)), None

    def value(self, obs: np.ndarray) -> np.ndarray:
        """Value estimate ``vpredz · ret_std + ret_mean``.

        :param obs: raw observation(s) ``(..., D)``.
        :return: value(s) ``(...)``, float64.
        """
        vpredz = self._tower(self.normalize(obs), "vf", "vffinal")[..., 0]
        return vpredz * self.ret_std + self.ret_mean


class ReferenceLSTMPolicy(ReferencePolicy):
    """Released LSTM agent: ``relu(fc 128) -> BasicLSTMCell(128) -> linear``.

    The value branch (same shape, separate weights and state) is decoded; :meth:`act` and
    :meth:`predict` run only the policy branch. See :class:`ReferencePolicy` for the parameters.
    """

    architecture: ClassVar[str] = "lstm"
    units: ClassVar[int] = LSTM_UNITS

    def reset(self) -> None:
        """Zero the hidden and cell state of both branches kept for :meth:`act`/:meth:`value`."""
        zeros = np.zeros((1, self.units))
        self.policy_state: tuple[np.ndarray, np.ndarray] = (zeros.copy(), zeros.copy())
        self.value_state: tuple[np.ndarray, np.ndarray] = (zeros.copy(), zeros.copy())

    def initial_state(self, n: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Zero ``(h, c)`` state for ``n`` parallel games.

        :param n: batch size.
        :return: two float64 arrays of shape ``(n, 128)``.
        """
        return np.zeros((n, self.units)), np.zeros((n, self.units))

    def _branch_step(
        self, x: np.ndarray, h: np.ndarray, c: np.ndarray, branch: str
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of one branch on normalized observations.

        :param x: normalized observations ``(n, D)``.
        :param h: hidden state ``(n, 128)``.
        :param c: cell state ``(n, 128)``.
        :param branch: ``"policy"`` or ``"value"``.
        :return: ``(output, h', c')``; output is ``(n, A)`` for the policy, ``(n, 1)`` for value.
        """
        w = self._w
        feat = np.maximum(x @ w[f"{branch}/fc/w"] + w[f"{branch}/fc/b"], 0.0)
        h, c = lstm_cell_step(feat, h, c, w[f"{branch}/lstm/w"], w[f"{branch}/lstm/b"])
        return h @ w[f"{branch}/out/w"] + w[f"{branch}/out/b"], h, c

    def step(
        self, obs: np.ndarray, state: tuple[np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Unclipped Gaussian mean and next state for a batch of raw observations.

        :param obs: raw observations ``(n, D)``.
        :param state: ``(h, c)``, each ``(n, 128)``.
        :return: ``(mean (n, A) float64, (h', c'))``.
        """
        mean, h, c = self._branch_step(self.normalize(obs), state[0], state[1], "policy")
        return mean, (h, c)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action for one raw observation; advances the kept policy state.

        :param obs: raw observation, shape ``(D,)``.
        :return: action, float32, shape ``(A,)``, within ``±action_bound``.
        """
        obs = self._check_obs(obs, batched_ok=False)
        mean, self.policy_state = self.step(obs[None, :], self.policy_state)
        return self._clip_action(mean[0])

    def value(self, obs: np.ndarray) -> np.ndarray:
        """Value estimate for one raw observation; advances the kept value-branch state.

        Call it with the same observation sequence as :meth:`act` to reproduce the original
        agent's value predictions.

        :param obs: raw observation, shape ``(D,)``.
        :return: scalar value (0-d float64 array), ``vpredz · ret_std + ret_mean``.
        """
        obs = self._check_obs(obs, batched_ok=False)
        h, c = self.value_state
        out, h, c = self._branch_step(self.normalize(obs[None, :]), h, c, "value")
        self.value_state = (h, c)
        return np.asarray(out[0, 0] * self.ret_std + self.ret_mean)

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | Sequence[bool] | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """SB3-style recurrent prediction (does not touch the state kept by :meth:`act`).

        :param observation: raw observation ``(D,)`` or batch ``(n, D)``.
        :param state: ``(h, c)`` of shape ``(n, 128)`` from the previous call, or ``None`` for
            zeros.
        :param episode_start: ``(n,)`` flags; row ``i``'s state is zeroed before the step when
            ``episode_start[i]`` is true.
        :param deterministic: must be true.
        :return: ``(action, (h', c'))``; action is ``(A,)`` for a single observation, else
            ``(n, A)``; the state is always ``(n, 128)`` (``n = 1`` for a single observation).
        :raises ValueError: if the state or flags do not match the batch.
        """
        _refuse_stochastic(deterministic)
        obs = self._check_obs(observation, batched_ok=True)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        n = batch.shape[0]
        if state is None:
            h, c = self.initial_state(n)
        else:
            if len(state) != 2:
                raise ValueError(f"state must be a tuple (h, c), got {len(state)} arrays")
            h = np.array(state[0], dtype=np.float64)  # copies: the caller's arrays stay intact
            c = np.array(state[1], dtype=np.float64)
            for label, arr in (("h", h), ("c", c)):
                if arr.shape != (n, self.units):
                    raise ValueError(
                        f"state {label} has shape {arr.shape}, expected ({n}, {self.units})"
                    )
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.shape != (n,):
                raise ValueError(f"episode_start has {starts.size} entries, expected {n}")
            h[starts] = 0.0
            c[starts] = 0.0
        mean, new_state = self.step(batch, (h, c))
        action = self._clip_action(mean)
        return (action[0] if single else action), new_state


_PLAYERS: dict[str, type[ReferencePolicy]] = {
    "mlp": ReferenceMLPPolicy,
    "lstm": ReferenceLSTMPolicy,
}


def _check_seat(seat: int | None) -> None:
    """Validate a seat index.

    :param seat: 0, 1 or ``None``.
    :raises ValueError: otherwise.
    """
    if seat is not None and (isinstance(seat, bool) or seat not in (0, 1)):
        raise ValueError(f"seat must be 0, 1 or None, got {seat!r}")


def _file_stem(path: Path) -> str:
    """File name without its ``.pkl`` (or, as in one released file, bare ``pkl``) suffix.

    :param path: the file.
    :return: the stem.
    """
    name = path.name
    for suffix in (".pkl", "pkl"):
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return name


def load_reference_agent(
    path: str | os.PathLike[str], game: str, seat: int | None = None
) -> ReferencePolicy:
    """Load a released agent as a numpy player.

    :param path: the parameter file (your own copy of the released ``agent-zoo`` file).
    :param game: one of :data:`REFERENCE_GAMES` (e.g. ``"sumo-ants"``).
    :param seat: the seat (agent index 0 or 1) the player will take, or ``None``; recorded as
        ``player.seat`` (:data:`ZOO_FILES` says which seat each released file was trained for).
    :return: a :class:`ReferenceMLPPolicy` or :class:`ReferenceLSTMPolicy` named by the file stem.
    :raises ValueError: for an unknown game or an invalid seat.
    :raises FileNotFoundError: if the file does not exist.
    :raises ReferenceFormatError: if the file is unsafe or malformed, or its dimensions do not
        match the game.
    """
    if game not in REFERENCE_GAMES:
        raise ValueError(
            f"unknown reference game {game!r}; valid names: {', '.join(REFERENCE_GAMES)}"
        )
    _check_seat(seat)
    spec = REFERENCE_GAMES[game]
    path = Path(path)
    vector = load_parameter_vector(path)
    wanted = expected_length(spec.architecture, spec.obs_dim, spec.act_dim)
    if vector.size != wanted:
        fits = _fitting_layouts(vector.size)
        if fits:
            found = "; ".join(f"{a} with obs dim {d}, act dim {k}" for a, d, k in fits)
            games = [
                name
                for name, g in REFERENCE_GAMES.items()
                if (g.architecture, g.obs_dim, g.act_dim) in fits
            ]
            hint = f" (a file for {', '.join(games)}?)" if games else ""
            detail = f"it fits: {found}{hint}"
        else:
            detail = "it fits no known layout (truncated or not a released agent?)"
        raise ReferenceFormatError(
            f"{path}: does not match game {game!r}: expected a {spec.architecture} agent with "
            f"obs dim {spec.obs_dim} and act dim {spec.act_dim} ({wanted} floats), found "
            f"{vector.size} floats; {detail}"
        )
    params = decode_parameters(vector, spec.architecture, spec.obs_dim, spec.act_dim, str(path))
    player_cls = _PLAYERS[spec.architecture]
    return player_cls(
        params,
        observation_dim=spec.obs_dim,
        action_dim=spec.act_dim,
        action_bound=spec.action_bound,
        name=_file_stem(path),
        game=game,
        seat=seat,
    )
