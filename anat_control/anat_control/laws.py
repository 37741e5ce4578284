"""Pluggable torque laws and the output stage every law goes through.

A torque law maps the measured state and the joint reference to joint efforts; it is
any object with a ``name`` and ``compute(q, v, q_d, v_d, a_d) -> tau``. ``make_law``
builds one by name, so a node or the offline simulation can switch laws by a parameter.
:class:`TorqueOutput` is the one place that checks inputs and bounds the result: a
non-finite input never produces a torque, and no torque exceeds the URDF effort limit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from anat_control.hierarchical import HierarchicalConfig, HierarchicalLaw
from anat_description.errors import ConfigError, InvalidInput
from anat_description.validation import finite_array


class TorqueLaw(Protocol):
    """The interface of a joint torque law."""

    name: str

    def compute(self, q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray,
                a_d: np.ndarray) -> np.ndarray:
        """Return joint efforts [N, N.m] for the state (q, v) and reference (q_d, v_d, a_d)."""
        ...


LAWS: dict[str, Callable[[pin.Model, HierarchicalConfig], TorqueLaw]] = {
    'hierarchical': HierarchicalLaw,
}


def make_law(name: str, model: pin.Model, gains: HierarchicalConfig) -> TorqueLaw:
    """Return the law called ``name``; raise ConfigError listing the valid names."""
    try:
        factory = LAWS[name]
    except KeyError:
        raise ConfigError(f'controller = {name!r} is not a known law; choose one of '
                          f'{sorted(LAWS)}') from None
    return factory(model, gains)


@dataclass(frozen=True)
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

    def compute(self, q: object, v: object, q_d: object, v_d: object,
                a_d: object) -> TorqueCommand:
        """Return the bounded command; raise InvalidInput on a malformed input or output."""
        n = self.n
        args = [finite_array(name, value, n) for name, value in
                (('q', q), ('v', v), ('q_d', q_d), ('v_d', v_d), ('a_d', a_d))]
        raw = np.asarray(self.law.compute(*args), dtype=float)
        if raw.shape != (n,) or not np.all(np.isfinite(raw)):
            raise InvalidInput(f'torque law {self.law.name!r} returned {raw!r}')
        tau = np.clip(raw, -self.effort_limit, self.effort_limit)
        return TorqueCommand(tau, raw, tau != raw)
