"""The bridge's port writes: a write timeout is a stall of this process, not a lost link."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import serial

from anat_hw_bridge.serial_bridge_node import WRITE_TIMEOUTS_LOST, SerialBridgeNode


class Port:
    """A port whose writes raise what ``outcomes`` says, in turn (None: written)."""

    def __init__(self, outcomes: list[Exception | None]) -> None:
        """The outcomes of the next writes."""
        self.outcomes = list(outcomes)

    def write(self, data: bytes) -> int:
        """Raise the next outcome, or take ``data``."""
        outcome = self.outcomes.pop(0)
        if outcome is not None:
            raise outcome
        return len(data)


def bridge(outcomes: list[Exception | None]) -> SimpleNamespace:
    """The state _send reads and writes, with a port and a record of _lost's calls."""
    lost: list[str] = []
    done = threading.Event()

    def on_lost(reason: str) -> None:
        lost.append(reason)
        done.set()
    return SimpleNamespace(port=Port(outcomes), counts={'write_timeouts': 0},
                           write_timeouts=0, last_write_ns=0, _lost=on_lost, lost=lost,
                           done=done)


def test_a_timeout_keeps_the_link_and_a_success_resets_the_count():
    """One 'Write timeout' (the bytes may be out): counted, the link kept, no loss."""
    timeout = serial.SerialTimeoutException('Write timeout')
    state = bridge([timeout, None, timeout, None])
    for _ in range(4):
        assert SerialBridgeNode._send(state, b'\x00frame') is True
    assert state.counts['write_timeouts'] == 2 and state.write_timeouts == 0
    assert not state.lost


def test_timeouts_in_a_row_are_a_lost_port():
    """WRITE_TIMEOUTS_LOST timeouts in a row: the port is taken for lost (reported once)."""
    timeout = serial.SerialTimeoutException('Write timeout')
    state = bridge([timeout] * WRITE_TIMEOUTS_LOST)
    results = [SerialBridgeNode._send(state, b'\x00frame') for _ in range(WRITE_TIMEOUTS_LOST)]
    assert results == [True] * (WRITE_TIMEOUTS_LOST - 1) + [False]
    assert state.done.wait(5.0)
    assert len(state.lost) == 1 and 'in a row' in state.lost[0]


def test_another_port_error_is_a_lost_port_at_once():
    """An OSError (the device went away) is a loss at the first write."""
    state = bridge([OSError(5, 'Input/output error')])
    assert SerialBridgeNode._send(state, b'\x00frame') is False
    assert state.done.wait(5.0) and 'Input/output error' in state.lost[0]
