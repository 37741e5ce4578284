"""The processes on this machine whose command line names a marker (a run's folder). Pure.

What a test, a benchmark or a runner checks after stopping what it started: nothing of
its own is left running. Reads /proc (Linux).
"""

from __future__ import annotations

from pathlib import Path


def processes_mentioning(marker: str) -> list[tuple[int, str]]:
    """(pid, command line) of each running process whose command line has ``marker``."""
    found = []
    for cmdline in Path('/proc').glob('[0-9]*/cmdline'):
        try:
            args = cmdline.read_bytes().replace(b'\0', b' ').decode(errors='replace')
        except OSError:
            continue
        if marker in args:
            found.append((int(cmdline.parent.name), args))
    return found


def leftover_processes(marker: str) -> list[str]:
    """Command lines of running processes that mention ``marker`` (a run's folder)."""
    return [args for _, args in processes_mentioning(marker)]
