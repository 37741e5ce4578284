"""Real-time scheduling options of a node process, and the executor choice."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from anat_description.errors import ConfigError
from anat_ros_util.executors import EXECUTORS, make_executor
from anat_ros_util.scheduling import apply_scheduling, parse_cpus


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
        apply_scheduling(100)
    assert apply_scheduling(0) == []


def test_fifo_and_affinity_are_applied_or_reported():
    """In a child process: FIFO 10 on CPU 0 is taken where permitted, else reported."""
    code = ('import os, sys\n'
            'from anat_ros_util.scheduling import apply_scheduling\n'
            'w = apply_scheduling(10, (0,))\n'
            'fifo = os.sched_getscheduler(0) == os.SCHED_FIFO\n'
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
