"""The one exception family of the ANAT workspace.

Every error raised on purpose by an ANAT package derives from :class:`AnatError`, so a
caller can catch the project's faults without hiding programming errors.
"""


class AnatError(Exception):
    """Base class of every error the ANAT packages raise on purpose."""


class ConfigError(AnatError, ValueError):
    """A configuration value breaks its rule; the message names field, value and rule."""


class InvalidInput(AnatError, ValueError):
    """A run-time input (state, reference, command) is malformed or not finite.

    ``kind`` says how, for counting and rate-limited reports: 'names' (unknown, missing
    or repeated joint names), 'length' (a field whose length does not match the names),
    'non_finite', or 'invalid' (anything else).
    """

    def __init__(self, message: str = '', kind: str = 'invalid') -> None:
        """The message for a person; ``kind`` for a counter."""
        super().__init__(message)
        self.kind = kind


class UnreachableTarget(AnatError):
    """A workspace target lies outside what the robot can reach."""


class ProtocolError(AnatError):
    """A frame on the microcontroller link is malformed or fails its check.

    ``reason`` is the NAK reason code of ``anat_hw_bridge.protocol`` (0: none).
    """

    def __init__(self, message: str = '', reason: int = 0) -> None:
        """The message for a person; ``reason`` for the answer on the link."""
        super().__init__(message)
        self.reason = reason


class InfeasibleTrajectory(AnatError):
    """A planned motion breaks a joint's position, velocity, acceleration or effort limit."""
