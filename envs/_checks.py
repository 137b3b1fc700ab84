"""Argument checks shared by the games and the SB3 layer (which reuses them from here)."""

from __future__ import annotations

__all__ = ["non_negative", "positive_fraction", "unit_interval"]


def unit_interval(value: float, what: str, hint: str = "") -> float:
    """Check that ``value`` is a number in [0, 1].

    :param value: the value to check.
    :param what: its name, for the error message (``"alpha"``, ``"delta"``...).
    :param hint: what the ends of the interval mean, added to the error message.
    :return: ``value`` as a float.
    :raises ValueError: unless ``0 <= value <= 1`` (a NaN fails too).
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number in [0, 1], got {value!r}") from None
    if not 0.0 <= number <= 1.0:
        meaning = f" ({hint})" if hint else ""
        raise ValueError(f"{what} must be in [0, 1]{meaning}, got {value!r}")
    return number


def non_negative(value: float, what: str, allow_inf: bool = False) -> float:
    """Check that ``value`` is a finite number >= 0 (or ``inf`` with ``allow_inf``).

    :param value: the value to check.
    :param what: its name, for the error message.
    :param allow_inf: accept ``inf`` (e.g. "no cap").
    :return: ``value`` as a float.
    :raises ValueError: for a negative number, a NaN, or an infinity not allowed.
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number >= 0, got {value!r}") from None
    if not (number >= 0.0 and (number < float("inf") or allow_inf)):
        bound = "a number >= 0 (inf allowed)" if allow_inf else "a finite number >= 0"
        raise ValueError(f"{what} must be {bound}, got {value!r}")
    return number


def positive_fraction(value: float, what: str) -> float:
    """Check that ``value`` is a number in (0, 1] (a share or scale that cannot be zero).

    :param value: the value to check.
    :param what: its name, for the error message.
    :return: ``value`` as a float.
    :raises ValueError: unless ``0 < value <= 1`` (a NaN fails too).
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number in (0, 1], got {value!r}") from None
    if not 0.0 < number <= 1.0:
        raise ValueError(f"{what} must be in (0, 1], got {value!r}")
    return number
