"""Stamps and the steady clock in integer nanoseconds, without a Time object per call.

``rclpy.time.Time(nanoseconds=t).to_msg()`` costs about 2 us and ``Clock.now()`` 3 us;
a 1 kHz loop that stamps three messages and reads the clock a few times a tick spent
1.5 % of its period on them. Pure: works on any ``builtin_interfaces/Time``-shaped
object.
"""

from __future__ import annotations

import time
from typing import Any

NS_PER_S = 1_000_000_000


def set_stamp(stamp: Any, t_ns: int) -> None:
    """Write ``t_ns`` [ns] into a builtin_interfaces/Time ``stamp`` (sec, nanosec)."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), NS_PER_S)


def steady_ns() -> int:
    """The steady (monotonic) clock [ns], rclpy's STEADY_TIME, without a Time object.

    Both read CLOCK_MONOTONIC; this costs 0.05 us where ``Clock.now()`` costs 3 us.
    """
    return time.monotonic_ns()


def stamp_refusal(stamp_ns: int, now_ns: int, tolerance_ns: int) -> str | None:
    """Why a message stamped ``stamp_ns`` is refused on arrival at ``now_ns`` [ns], or None.

    A receiver judges freshness by arrival on its own clock, never by the sender's
    stamp; a stamp further than ``tolerance_ns`` from that clock (in the future or in
    the past: a clock that jumped, a sender on another clock, a forged message) is
    refused rather than trusted.
    """
    offset_ns = int(stamp_ns) - int(now_ns)
    if abs(offset_ns) <= tolerance_ns:
        return None
    return (f'stamp {offset_ns * 1e-9:+.3f} s from this clock (tolerance '
            f'{tolerance_ns * 1e-9:g} s)')
