"""Real-time scheduling of a control process: SCHED_FIFO priority and CPU affinity (Linux).

A 1 kHz loop on a shared machine misses periods when the kernel hands its core to
another process for a time slice. As ros2_control's controller manager does (its
``thread_priority`` of 50), a loop process asks for SCHED_FIFO, which preempts every
normal process; without the right (root, CAP_SYS_NICE or an ``rtprio`` limit in
/etc/security/limits.conf) it says so and runs on the default scheduler.

Only the thread that spins the executor gets the priority, once the middleware's
threads exist (as ros2_control raises its update thread, not the DDS threads): two
SCHED_FIFO threads on one core where one spins on a lock the other holds never come
back, and Fast DDS threads do spin. Without a priority the CPU set applies to the whole
process, set before ``rclpy.init`` so that every thread inherits it; with one, only the
spinning thread is pinned: a FIFO thread that saturates its core would starve the
normal threads beside it (the kernel lends them 5 % of the core). Pure (no rclpy).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from anat_description.errors import ConfigError

#: SCHED_FIFO priorities Linux accepts; 0 means the default scheduler.
PRIORITIES = range(0, 100)


def parse_cpus(text: str) -> tuple[int, ...]:
    """'0,2-3' -> (0, 2, 3); ConfigError for anything else."""
    cpus: list[int] = []
    try:
        for part in (p.strip() for p in text.split(',') if p.strip()):
            low, _, high = part.partition('-')
            cpus.extend(range(int(low), int(high or low) + 1))
    except ValueError:
        raise ConfigError(f"cpus = {text!r} must be a list like '1' or '0,2-3'") from None
    if not cpus or min(cpus) < 0:
        raise ConfigError(f"cpus = {text!r} must name CPUs >= 0, like '1' or '0,2-3'")
    return tuple(sorted(set(cpus)))


def check_priority(priority: int) -> int:
    """``priority`` if it is 0..99; ConfigError otherwise."""
    if priority not in PRIORITIES:
        raise ConfigError(f'priority = {priority} must be in [0, 99] (0: no real-time '
                          'scheduling)')
    return priority


def apply_affinity(cpus: Sequence[int]) -> list[str]:
    """Run this process (and the threads it starts later) on ``cpus``; the warnings."""
    if not cpus:
        return []
    try:
        os.sched_setaffinity(0, set(cpus))
    except (OSError, ValueError) as exc:
        return [f'could not run on CPUs {list(cpus)} ({exc}); running on '
                f'{sorted(os.sched_getaffinity(0))}']
    return []


def apply_priority(priority: int) -> list[str]:
    """SCHED_FIFO ``priority`` for the calling thread only (0: leave it); the warnings."""
    if check_priority(priority) == 0:
        return []
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread
    except (OSError, AttributeError) as exc:
        return [f'could not get SCHED_FIFO priority {priority} ({exc}); running on the '
                'default scheduler (needs root, CAP_SYS_NICE or an rtprio limit)']
    return []
