"""Shared checks for configuration dataclasses and run-time inputs.

They raise :class:`ConfigError` (configuration) or :class:`InvalidInput` (run time) with a
message that names the field, the value and the rule. NaN and inf are checked explicitly;
nothing here relies on ``assert``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from anat_description.errors import ConfigError, InvalidInput


def require_finite(field: str, value: float) -> float:
    """Return ``value`` as float; raise ConfigError if it is NaN or infinite."""
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f'{field} = {value} must be a finite number')
    return value


def require_positive(field: str, value: float, *, allow_zero: bool = False) -> float:
    """Return ``value``; raise ConfigError unless it is finite and > 0 (>= 0 if allowed)."""
    value = require_finite(field, value)
    if allow_zero and value < 0.0:
        raise ConfigError(f'{field} = {value} must be >= 0')
    if not allow_zero and value <= 0.0:
        raise ConfigError(f'{field} = {value} must be > 0')
    return value


def require_vector(
    field: str,
    values: Sequence[float],
    length: int,
    *,
    positive: bool = False,
    allow_zero: bool = False,
) -> tuple[float, ...]:
    """Return ``values`` as a tuple of ``length`` finite floats, each checked by element."""
    items = tuple(values)
    if len(items) != length:
        raise ConfigError(f'{field} has {len(items)} values, expected {length}')
    if positive:
        return tuple(
            require_positive(f'{field}[{i}]', v, allow_zero=allow_zero)
            for i, v in enumerate(items)
        )
    return tuple(require_finite(f'{field}[{i}]', v) for i, v in enumerate(items))


def finite_array(field: str, value: object, length: int) -> np.ndarray:
    """Return ``value`` as a float64 array of ``length``; raise InvalidInput otherwise.

    Used on the control path: a NaN or a wrong size never reaches the math.
    """
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (length,):
        raise InvalidInput(f'{field} has shape {array.shape}, expected ({length},)', 'length')
    if not np.all(np.isfinite(array)):
        bad = [i for i in range(length) if not math.isfinite(array[i])]
        raise InvalidInput(f'{field} has non-finite values at indices {bad}', 'non_finite')
    return array


def require_periods(field: str, value: float, period: float, why: str = '') -> float:
    """``value`` [s] if it lasts at least two control periods of ``period`` [s].

    A timeout on what comes once a period must allow two: an answer comes for the
    previous period, so a single period would count every one as missing. ``why`` says
    what a shorter one would do. Raises ConfigError naming the field, value and rule.
    """
    require_positive(field, value)
    if value < 2.0 * period:
        raise ConfigError(f'{field} = {value:g} s must be at least two periods '
                          f'(2 / rate = {2.0 * period:g} s)' + (f': {why}' if why else ''))
    return value
