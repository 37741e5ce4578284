"""Pluggable torque laws and the output stage every law goes through.

A torque law maps the measured state and the joint reference to joint efforts; it is
any object with a ``name`` and ``compute(q, v, q_d, v_d, a_d) -> tau``. ``make_law``
builds one by name, so a node or the offline simulation can switch laws by a parameter.
:class:`TorqueOutput` is the one place that checks inputs and bounds the result: a
non-finite input never produces a torque, and no torque exceeds the URDF effort limit.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from anat_control.baseline_laws import ComputedTorqueLaw, PdGravityLaw
from anat_control.hierarchical import HierarchicalConfig, HierarchicalLaw
from anat_description.errors import ConfigError, InvalidInput
from anat_description.validation import finite_array


class TorqueLaw(Protocol):
    """The interface of a joint torque law.

    ``propagates_non_finite`` is True for a law whose torque is non-finite whenever an
    input is: :class:`TorqueOutput` then checks the torque only and names the bad input
    when it is not finite, instead of checking the five inputs on every call.
    """

    name: str
    propagates_non_finite: bool

    def compute(self, q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray,
                a_d: np.ndarray) -> np.ndarray:
        """Return joint efforts [N, N.m] for the state (q, v) and reference (q_d, v_d, a_d)."""
        ...


#: The laws by name (the controller's ``controller`` parameter): the paper's, and the two
#: it is compared with (:mod:`anat_control.baseline_laws`).
LAWS: dict[str, Callable[[pin.Model, HierarchicalConfig], TorqueLaw]] = {
    'hierarchical': HierarchicalLaw,
    'computed_torque': ComputedTorqueLaw,
    'pd_gravity': PdGravityLaw,
}


def make_law(name: str, model: pin.Model, gains: HierarchicalConfig) -> TorqueLaw:
    """Return the law called ``name``; raise ConfigError listing the valid names."""
    try:
        factory = LAWS[name]
    except KeyError:
        raise ConfigError(f'controller = {name!r} is not a known law; choose one of '
                          f'{sorted(LAWS)}') from None
    return factory(model, gains)


_F8 = np.dtype(np.float64)
_INPUTS = ('q', 'v', 'q_d', 'v_d', 'a_d')


@dataclass(frozen=True, slots=True)
class TorqueCommand:
    """Bounded efforts [N, N.m]; ``raw`` before saturation, ``saturated`` per joint."""

    tau: np.ndarray
    raw: np.ndarray
    saturated: np.ndarray


class TorqueOutput:
    """Validate a law's inputs and clamp its output to the model's effort limits."""

    def __init__(self, law: TorqueLaw, model: pin.Model) -> None:
        """Wrap ``law``; the limits come from the URDF (``model.effortLimit``)."""
        self.law = law
        self.n = int(model.nv)
        self.effort_limit = np.asarray(model.effortLimit, dtype=float)
        if np.any(~np.isfinite(self.effort_limit)) or np.any(self.effort_limit <= 0.0):
            raise ConfigError(f'effort limits {self.effort_limit.tolist()} must be finite '
                              'and > 0 for every active joint')
        self._low = -self.effort_limit
        self._propagates = bool(getattr(law, 'propagates_non_finite', False))
        self._law_compute = law.compute
        self._shape = (self.n,)
        self._zero = np.zeros(self.n)

    def compute(self, q: object, v: object, q_d: object, v_d: object,
                a_d: object) -> TorqueCommand:
        """Return the bounded command; raise InvalidInput on a malformed input or output."""
        raw = self.raw(q, v, q_d, v_d, a_d)
        tau = np.minimum(np.maximum(raw, self._low), self.effort_limit)
        return TorqueCommand(tau, raw, tau != raw)

    def raw(self, q: object, v: object, q_d: object, v_d: object, a_d: object
            ) -> np.ndarray:
        """The law's torque [N, N.m] before saturation, inputs and output checked.

        (n,) float64 arrays go straight to a law that propagates non-finite values; its
        torque is checked, and a non-finite one is traced back to the input. Anything else
        (lists, other shapes or types) is converted and checked first. Either way the
        error names the input and its shape or non-finite entries.
        """
        given = (q, v, q_d, v_d, a_d)
        args = (typing.cast(tuple[np.ndarray, ...], given)
                if self._propagates and _plain(self._shape, *given) else self._checked(given))
        raw = self._law_compute(*args)
        if (type(raw) is not np.ndarray or raw.shape != self._shape
                or not math.isfinite(raw.dot(self._zero))):  # NaN * 0, inf * 0: NaN
            self._checked(args)  # raises if an input was the cause
            raise InvalidInput(f'torque law {self.law.name!r} returned {raw!r}')
        return raw

    def _checked(self, args: tuple[object, ...]) -> tuple[np.ndarray, ...]:
        """``args`` as (n,) float64 arrays; InvalidInput naming the first bad one."""
        return tuple(finite_array(name, value, self.n) for name, value in
                     zip(_INPUTS, args, strict=True))


def _plain(shape: tuple[int], q: object, v: object, q_d: object, v_d: object, a_d: object
           ) -> bool:
    """Whether all five are float64 ndarrays of ``shape`` (types, not values)."""
    return (type(q) is type(v) is type(q_d) is type(v_d) is type(a_d) is np.ndarray
            and q.dtype is v.dtype is q_d.dtype is v_d.dtype is a_d.dtype is _F8
            and q.shape == v.shape == q_d.shape == v_d.shape == a_d.shape == shape)
