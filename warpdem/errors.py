"""Exceptions and input checks shared by the host modules.

Every check names the field, the value, the allowed range and the unit, so a user can fix the
scene without reading the source.
"""

from __future__ import annotations

import math

import numpy as np


class SimulationError(RuntimeError):
    """A run went wrong (non-finite values, lost contacts, ...); the message names step and remedy."""


class NumericalSafetyWarning(UserWarning):
    """A run may be inaccurate (large overlaps, ...). Turn into errors with ``warnings.simplefilter``."""


def check_number(field: str, value, unit: str) -> float:
    """Return ``value`` as float if it is a real number: not a bool (``true`` is not 1), not a
    string, not None; else raise ``ValueError`` naming the field and the type found."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{field} = {value!r}: must be a number [{unit}], not {_type_name(value)}")
    return float(value)


def check_flag(field: str, value) -> bool:
    """Return ``value`` if it is true or false (a bool); a string such as "false" or a number is
    an error, not a truth value."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{field} = {value!r}: must be true or false, not {_type_name(value)}")
    return bool(value)


def _type_name(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "a true/false value"
    if isinstance(value, str):
        return "a string"
    if value is None:
        return "empty (None)"
    if isinstance(value, (list, tuple, dict, np.ndarray)):
        return f"a {type(value).__name__}"
    return f"a {type(value).__name__}"


def check_positive(field: str, value, unit: str) -> float:
    """Return ``value`` as float if it is finite and > 0, else raise ``ValueError``."""
    v = check_number(field, value, unit)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{field} = {value!r}: must be a finite number > 0 [{unit}]")
    return v


def check_whole_count(field: str, value, unit: str) -> int:
    """An integer > 0 (not a bool, not 2.5, not "10"), as int."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{field} = {value!r}: must be a whole number > 0 [{unit}]")
    return int(value)


def check_range(field: str, value, lo: float, hi: float, unit: str, lo_open=False, hi_open=False) -> float:
    """Return ``value`` as float if it lies in the interval, else raise ``ValueError``."""
    v = check_number(field, value, unit)
    bad_lo = v <= lo if lo_open else v < lo
    bad_hi = v >= hi if hi_open else v > hi
    if not math.isfinite(v) or bad_lo or bad_hi:
        interval = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
        raise ValueError(f"{field} = {value!r}: must lie in {interval} [{unit}]")
    return v


def _numbers_array(values, expected: str) -> np.ndarray:
    """``values`` as a float64 array; true/false or text anywhere in it, or a ragged nesting, is a
    ValueError saying ``expected``."""
    raw = np.asarray(values, dtype=object) if not isinstance(values, np.ndarray) else values
    if raw.dtype == bool or (raw.dtype == object and any(isinstance(v, (bool, np.bool_, str)) for v in raw.ravel())):
        raise ValueError(f"{expected} (true/false or text)")
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(expected) from exc


def check_vectors(field: str, values, count: int | None, unit: str) -> np.ndarray:
    """Return ``values`` as a finite float64 array of shape (count, 3) (count=None: any)."""
    a = _numbers_array(values, f"{field}: expected numbers of shape (N, 3) [{unit}], got {values!r}")
    if a.ndim == 1 and a.shape[0] == 3:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3 or (count is not None and a.shape[0] != count):
        want = f"({count}, 3)" if count is not None else "(N, 3)"
        raise ValueError(f"{field}: expected shape {want} [{unit}], got {a.shape}")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"{field}[{k}] = {a[k].tolist()}: must be finite [{unit}] ({int(bad.sum())} such rows)")
    return a


def check_indices(field: str, values, width: int) -> np.ndarray:
    """Return ``values`` as an int64 array of shape (N, ``width``): whole numbers only (2.0 is
    taken, 2.5, true or text is an error naming the first bad row), never truncated."""
    a = _numbers_array(values, f"{field}: expected whole-number indices of shape (N, {width})")
    if a.size % width or (a.ndim > 1 and a.shape[-1] != width):
        raise ValueError(f"{field}: expected shape (N, {width}), got {a.shape}")
    a = a.reshape(-1, width)
    bad = ~(np.isfinite(a) & (a == np.round(a))).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"{field}[{k}] = {a[k].tolist()}: indices must be whole numbers ({int(bad.sum())} such rows)")
    return a.astype(np.int64)


def check_vector3(field: str, value, unit: str) -> tuple[float, float, float]:
    """Return one finite 3-vector as a tuple."""
    a = check_vectors(field, value, 1, unit)[0]
    return (float(a[0]), float(a[1]), float(a[2]))


def check_choice(field: str, value, choices) -> str:
    """Return ``value`` if it is one of ``choices``, else raise ``ValueError`` listing them."""
    if value not in choices:
        raise ValueError(f"{field} = {value!r}: must be one of {', '.join(repr(c) for c in choices)}")
    return value
