"""Stamps and the steady clock in integer nanoseconds, without a Time object per call.

``rclpy.time.Time(nanoseconds=t).to_msg()`` costs about 2 us and ``Clock.now()`` 3 us;
a 1 kHz loop that stamps three messages and reads the clock a few times a tick spent
1.5 % of its period on them. Pure: works on any ``builtin_interfaces/Time``-shaped
object.
"""

from __future__ import annotations

import struct
import time
from typing import Any

NS_PER_S = 1_000_000_000


def stamp_ns(stamp: Any) -> int:
    """A builtin_interfaces Time or Duration (any object with sec, nanosec) in [ns]."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def cdr_time_ns(data: bytes) -> int:
    """The first builtin_interfaces/Time [ns] of a serialized message, read in place.

    A Header's stamp, a rosgraph_msgs/Clock's time: CDR puts a 4-byte encapsulation
    header first (its second byte says the byte order, 1: little endian), then the
    int32 sec and the uint32 nanosec. Raises ValueError when ``data`` is too short.
    """
    if len(data) < 12:
        raise ValueError(f'{len(data)} bytes hold no time')
    sec, nanosec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * NS_PER_S + nanosec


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


class QueueLag:
    """Whether a message waited in a queue: its arrival - stamp against its recent floor.

    The callback's time is the arrival a node can see; after a stall of the process a
    message that the middleware received long ago runs with a fresh-looking arrival.
    Its lag (callback time - stamp) then stands out above the floor of the recent lags,
    which holds the transport time and any offset between the two clocks (other hosts).
    A lag more than ``limit_ns`` [ns] above the lowest lag of the last ``memory_ns`` of
    arrivals says the message is stale. The memory is arrival time, not a message
    count, so a whole queue replayed at once cannot lift the floor; a clock that steps
    is followed after ``memory_ns``. Pure (times are arguments).
    """

    def __init__(self, limit_ns: int, memory_ns: int = 2_000_000_000,
                 buckets: int = 4) -> None:
        """No lag seen yet; the floor is kept per ``memory_ns / buckets`` of arrivals."""
        self.limit_ns = int(limit_ns)
        self.bucket_ns = max(1, int(memory_ns) // buckets)
        self.buckets = int(buckets)
        self._mins: list[list[int]] = []  # [bucket, lowest lag in it], oldest first
        self.wait_ns = 0  # [ns] how long the newest message waited: its lag above the floor

    def stale(self, stamp_ns: int, arrival_ns: int) -> bool:
        """Note the message and say whether it waited more than the limit."""
        lag = int(arrival_ns) - int(stamp_ns)
        bucket = int(arrival_ns) // self.bucket_ns
        mins = self._mins
        while mins and mins[0][0] <= bucket - self.buckets:
            del mins[0]
        floor = min([lag, *(m[1] for m in mins)])
        if mins and mins[-1][0] == bucket:
            mins[-1][1] = min(mins[-1][1], lag)
        else:
            mins.append([bucket, lag])
        self.wait_ns = lag - floor
        return self.wait_ns > self.limit_ns
