"""The drive's own reaction when commands stop: ``hold``, ``brake`` or ``zero``.

What a motor drive does when its controller goes silent (the mock plant now, the
microcontroller of the hardware bridge later), the ``on_command_loss`` parameter:

- ``hold`` (the default): a local PD at the position where the commands stopped, plus a
  feed-forward torque: the model's gravity torque there (a drive with a gravity table),
  or the last commanded torque (a microcontroller that knows no model). The robot stays
  where it was, against gravity: joint 1 of the ANAT carries about 63 N.
- ``brake``: an ideal mechanical brake, the state frozen (the ANAT may not have one).
- ``zero``: zero torque. Joint 1 falls onto its lower stop; it is there so that a test
  can show why it is not the default.

The hold is :class:`anat_description.hold.GravityHold` (its gains: see there), which
the controller's safe state uses too. Pure (no rclpy, no clock).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from anat_description.errors import ConfigError
from anat_description.hold import GravityHold
from anat_hw_bridge.plant import Plant, PlantState

#: The reactions, the default first.
ON_COMMAND_LOSS = ('hold', 'brake', 'zero')
#: [ns] the longest step of the drive's own PD loop (1 kHz): a drive runs its loop at its
#: rate, not its host's. At the default hold gains (50 rad/s) a PD sampled every 10 ms
#: (a plant at 100 Hz) is unstable on the light modules: 27 rad/s within 2 s.
DRIVE_PERIOD_NS = 1_000_000


def check_reaction(name: str) -> str:
    """``name`` if it is one of :data:`ON_COMMAND_LOSS`; ConfigError otherwise."""
    if name not in ON_COMMAND_LOSS:
        raise ConfigError(f'on_command_loss = {name!r} must be one of {list(ON_COMMAND_LOSS)}')
    return name


def hold_over(plant: Plant, hold: GravityHold, state: PlantState, dt_ns: int,
              period_ns: int, measure: Callable[[PlantState], tuple[np.ndarray, np.ndarray]],
              first: tuple[np.ndarray, np.ndarray] | None = None
              ) -> tuple[PlantState, np.ndarray]:
    """The ``hold`` reaction over ``dt_ns`` [ns]: the new state and the last torque.

    The drive's PD runs at its own rate whatever its host's tick does: over a gap (a
    tick, or a stalled one) it is evaluated once per ``period_ns``, at most
    DRIVE_PERIOD_NS, on ``measure(state)`` (the encoders), ``first`` being the reading at
    the start if it is known. A PD held over the whole gap would be unstable
    (w dt >> 1).
    """
    q, v = first if first is not None else measure(state)
    tau = hold.torque(q, v)
    remaining = int(dt_ns)
    step_ns = min(int(period_ns), DRIVE_PERIOD_NS)
    while remaining > 0:
        h_ns = min(remaining, step_ns)
        tau = hold.torque(q, v)
        state = plant.step(state, tau, h_ns * 1e-9)
        remaining -= h_ns
        if remaining > 0:
            q, v = measure(state)
    return state, tau
