"""The two microcontroller endpoints the bridge speaks to, for the tests: one host for both.

``endpoint(kind, tmp_path, mode)`` starts the emulated microcontroller
(``anat_mcu_emulator``) or the C firmware under simavr (``anat_firmware_sim``) on a pty
linked at ``tmp_path/mcu`` and stops it by pid at the end, even when the test fails.
:class:`Host` is pyserial on that pty with the protocol's codec, reading as soon as
bytes come.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pinocchio as pin
import serial

from anat_description.model import load_model
from anat_hw_bridge import firmware_sim
from anat_hw_bridge import protocol as p

ANAT = load_model()
ENDPOINTS = ('emulator', 'firmware')
MODULES = {'emulator': 'anat_hw_bridge.mcu_emulator', 'firmware': 'anat_hw_bridge.firmware_sim'}


@contextmanager
def endpoint(kind: str, tmp_path: Path, mode: str = 'lockstep', *options: str
             ) -> Iterator[tuple[subprocess.Popen, Path]]:
    """``kind`` ('emulator' or 'firmware') on a pty at tmp_path/mcu; stopped at the end."""
    link = tmp_path / 'mcu'
    log_path = tmp_path / f'{kind}.log'
    log = open(log_path, 'w')
    proc = subprocess.Popen([sys.executable, '-m', MODULES[kind], '--mode', mode, '--link',
                             str(link), *options], stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60.0
        while not link.exists():
            assert proc.poll() is None and time.monotonic() < deadline, log_path.read_text()
            time.sleep(0.02)
        yield proc, link
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=20.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.close()


def harness_figures(log_path: Path) -> dict:
    """The simavr harness's closing figures from the firmware's log."""
    return firmware_sim.harness_figures(log_path.read_text())


class Host:
    """The host's end: pyserial on the pty, the codec, a decoder, every byte kept."""

    def __init__(self, link: Path | str) -> None:
        """Open ``link`` (1 Mbaud: a pty ignores it)."""
        self.port = serial.serial_for_url(str(link), baudrate=1_000_000, timeout=0.002)
        self.decoder = p.FrameDecoder(None)
        self.seq = 0
        self.received = bytearray()
        self.pending: list[p.Message] = []

    def send(self, msg: p.Message) -> int:
        """Encode and write ``msg`` with the next seq; that seq."""
        seq = self.seq
        self.port.write(p.encode(msg, seq))
        self.seq = (seq + 1) & 0xFF
        return seq

    def read(self, until: float = 10.0, want: type | None = p.State,
             count: int = 1) -> list[p.Message]:
        """Frames until ``count`` of type ``want`` came (None: for ``until`` s)."""
        out, self.pending = self.pending, []
        deadline = time.monotonic() + until
        while time.monotonic() < deadline:
            data = self.port.read(max(1, self.port.in_waiting))
            self.received += data
            out += [m for m, _ in self.decoder.feed(data)]
            if want is not None and sum(isinstance(m, want) for m in out) >= count:
                break
        return out

    def handshake(self) -> p.Ident:
        """HELLO -> IDENT; what came after it is kept for the next read."""
        self.send(p.Hello())
        got = self.read(30.0, p.Ident)
        ident = [m for m in got if isinstance(m, p.Ident)]
        assert ident, f'no IDENT: {got}'
        self.pending = got[got.index(ident[0]) + 1:]
        return ident[0]

    def close(self) -> None:
        """Close the port (the endpoint sees its host hang up)."""
        self.port.close()


def states(messages: list[p.Message]) -> list[p.State]:
    """The STATE frames among ``messages``."""
    return [m for m in messages if isinstance(m, p.State)]


def torque_counts(ident: p.Ident, tau: np.ndarray) -> tuple[int, ...]:
    """``tau`` [N, N.m] in the fixed point IDENT announces."""
    return tuple(int(round(t / (j.torque_lsb * 1e-6)))
                 for t, j in zip(tau, ident.joints, strict=True))


def gravity(q: np.ndarray) -> np.ndarray:
    """The model's gravity torque at ``q`` [N, N.m]."""
    return pin.computeGeneralizedGravity(ANAT.model, ANAT.model.createData(), q).copy()


def joint1(state: p.State, ident: p.Ident) -> float:
    """Joint 1 [m] from its encoder count."""
    return state.joints[0].count / ident.joints[0].counts_per_unit
