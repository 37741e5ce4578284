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

from anat_description.errors import ConfigError

#: The reactions, the default first.
ON_COMMAND_LOSS = ('hold', 'brake', 'zero')


def check_reaction(name: str) -> str:
    """``name`` if it is one of :data:`ON_COMMAND_LOSS`; ConfigError otherwise."""
    if name not in ON_COMMAND_LOSS:
        raise ConfigError(f'on_command_loss = {name!r} must be one of {list(ON_COMMAND_LOSS)}')
    return name
