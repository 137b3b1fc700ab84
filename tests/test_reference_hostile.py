"""Hostile reference parameter files (issue #10, item 5): built here, refused cheaply."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from sb3_selfplay.reference import (
    MAX_PARAMETER_BYTES,
    ReferenceFormatError,
    load_parameter_vector,
)

try:
    from numpy._core import multiarray  # numpy >= 2
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core import multiarray  # type: ignore[no-redef]


class _StridedView:
    """Pickles as ``numpy.ndarray(shape, float32, 4 bytes, 0, strides)``: a view of 4 bytes."""

    def __init__(self, shape: tuple[int, ...], strides: tuple[int, ...]) -> None:
        self.shape, self.strides = shape, strides

    def __reduce__(self):
        return (np.ndarray, (self.shape, np.dtype("f4"), b"abcd", 0, self.strides))


class _Reconstruct:
    """Pickles as ``_reconstruct(ndarray, shape, b'b')`` with a shape other than numpy's (0,)."""

    def __reduce__(self):
        return (multiarray._reconstruct, (np.ndarray, (10**6,), b"b"))


def _write(tmp_path: Path, name: str, obj) -> Path:
    path = tmp_path / name
    path.write_bytes(pickle.dumps(obj, protocol=3))
    return path


@pytest.mark.parametrize("shape", [(500_000_000,), (10**15,)])
def test_zero_stride_view_is_refused_before_any_copy(tmp_path, shape):
    path = _write(tmp_path, "zero-stride.pkl", _StridedView(shape, (0,)))
    assert path.stat().st_size < 200
    with pytest.raises(ReferenceFormatError, match=r"zero-stride\.pkl.*numpy\.ndarray"):
        load_parameter_vector(path)


def test_reconstruct_of_a_non_empty_array_is_refused(tmp_path):
    path = _write(tmp_path, "reconstruct.pkl", _Reconstruct())
    with pytest.raises(ReferenceFormatError, match=r"reconstruct\.pkl.*_reconstruct"):
        load_parameter_vector(path)


def test_vector_larger_than_any_released_file_is_refused(tmp_path):
    big = np.zeros(MAX_PARAMETER_BYTES // 4 + 1, dtype=np.float32)
    path = _write(tmp_path, "big.pkl", big)
    with pytest.raises(ReferenceFormatError, match=r"big\.pkl.*larger than any released"):
        load_parameter_vector(path)


def test_oversized_file_is_refused_unread(tmp_path):
    path = tmp_path / "huge.pkl"
    with open(path, "wb") as handle:
        handle.truncate(2**33)  # sparse: only its size is looked at
    with pytest.raises(ReferenceFormatError, match=r"huge\.pkl.*far larger"):
        load_parameter_vector(path)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_parameters_are_refused(tmp_path, bad):
    vector = np.ones(100, dtype=np.float32)
    vector[17] = bad
    with pytest.raises(ReferenceFormatError, match=r"nonfinite\.pkl.*1 NaN or infinite"):
        load_parameter_vector(_write(tmp_path, "nonfinite.pkl", vector))
    all_nan = np.full(100, np.nan, dtype=np.float32)
    with pytest.raises(ReferenceFormatError, match="100 NaN or infinite values of 100"):
        load_parameter_vector(_write(tmp_path, "allnan.pkl", all_nan))


def test_genuine_vector_still_loads(tmp_path):
    vector = np.arange(MAX_PARAMETER_BYTES // 4 - 100, dtype=np.float32)
    loaded = load_parameter_vector(_write(tmp_path, "ok.pkl", vector))
    np.testing.assert_array_equal(loaded, vector)
    assert loaded.flags.writeable and loaded.dtype == np.float32
