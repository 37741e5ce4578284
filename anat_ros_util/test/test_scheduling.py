"""Real-time scheduling options of a node process, and the executor choice."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from anat_description.errors import ConfigError
from anat_ros_util.executors import EXECUTORS, make_executor
from anat_ros_util.scheduling import apply_affinity, apply_priority, check_priority, parse_cpus


def test_cpu_lists_parse_like_taskset():
    """'1', '0,2-3' and duplicates; anything else is refused with the expected form."""
    assert parse_cpus('1') == (1,)
    assert parse_cpus('0,2-3, 2') == (0, 2, 3)
    for bad in ('', 'x', '1-a', '-1'):
        with pytest.raises(ConfigError, match='cpus = '):
            parse_cpus(bad)


def test_priority_outside_linux_range_is_refused():
    """SCHED_FIFO priorities are 1..99; 0 leaves the scheduler alone."""
    with pytest.raises(ConfigError, match=r'priority = 100 must be in \[0, 99\]'):
        check_priority(100)
    with pytest.raises(ConfigError, match=r'priority = -1 must be in'):
        apply_priority(-1)
    assert apply_priority(0) == [] and apply_affinity(()) == []


def test_fifo_and_affinity_are_applied_or_reported():
    """In a child process: CPU 0 for all, FIFO 10 for the calling thread only.

    A thread started before keeps the normal scheduler: the middleware's threads must
    not be SCHED_FIFO (one that spins would starve another on the same core).
    """
    code = ('import os, sys, threading\n'
            'from anat_ros_util.scheduling import apply_affinity, apply_priority\n'
            'w = apply_affinity((0,))\n'
            'seen = {}\n'
            'go = threading.Event()\n'
            'def other():\n'
            '    go.wait()\n'
            '    seen["other"] = os.sched_getscheduler(0)\n'
            't = threading.Thread(target=other); t.start()\n'
            'w += apply_priority(10)\n'
            'go.set(); t.join()\n'
            'fifo = os.sched_getscheduler(0) == os.SCHED_FIFO\n'
            'assert seen["other"] != os.SCHED_FIFO\n'
            'print(fifo, sorted(os.sched_getaffinity(0)), len(w))\n'
            'sys.exit(0 if fifo or any("SCHED_FIFO" in x for x in w) else 1)\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    fifo, cpus, _ = result.stdout.split(' ', 2)
    assert cpus == '[0]' or fifo == 'False'
    assert os.sched_getscheduler(0) != os.SCHED_FIFO  # this process is untouched


def test_executors_by_name():
    """'single' and 'events' build; another name lists the choices."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        for name in EXECUTORS:
            assert make_executor(name, context) is not None
        with pytest.raises(ConfigError, match=r"executor 'multi' is not one of \['single', "):
            make_executor('multi', context)
    finally:
        rclpy.shutdown(context=context)
