"""``anat_mcu_emulator``: the ANAT's microcontroller on a pseudo-terminal.

It speaks PROTOCOL.md as the firmware does, on a pty (its path is printed, and linked
at ``--link`` if given) or with ``--tcp PORT`` on 127.0.0.1:PORT (pyserial's
``socket://`` URL; one host at a time, the next one when it hangs up), with the plant
core and the actuator chain behind it (:mod:`anat_hw_bridge.mcu`). Any program that
opens it with pyserial, the bridge node first, talks to it as to the real board.

- ``--mode realtime``: a control tick every ``--period-us`` on the wall clock; each
  tick's STATE is written when the UART, paced at ``--baud`` (10 bits a byte), has
  room for it, and dropped (counted) when it has not, so the wire limit is real.
- ``--mode lockstep``: one tick per COMMAND frame, as fast as the host answers; the
  STATE of the present tick is sent after each handshake, and again on a HEARTBEAT.

It is a process of its own, as the microcontroller is a chip of its own. SIGINT and
SIGTERM end it; the link is removed.
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import socket
import sys
import time
import tty
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from anat_description.errors import AnatError
from anat_description.model import load_model
from anat_hw_bridge.command_loss import ON_COMMAND_LOSS
from anat_hw_bridge.mcu import Mcu, McuConfig
from anat_hw_bridge.plant import Plant, PlantState

MODES = ('realtime', 'lockstep')


class PacedWriter:
    """Writes frames to ``fd`` no faster than ``baud`` allows (10 bits a byte).

    As the firmware's transmit buffer does: a STATE that finds the UART busy waits as
    the newest one, and goes out when the UART is free (:meth:`flush`); a newer STATE
    replaces it (the older is counted in ``dropped``). Answers to the host (IDENT, NAK,
    FAULT) always go out, after what is on the wire. Bytes the host's
    side has no room for (the pty's buffer is full: the host stopped reading) are lost
    as on a UART whose receiver overflows (``overflowed``); the host resyncs at the next
    delimiter.
    """

    def __init__(self, fd: int, baud: int) -> None:
        """Idle, at ``baud`` [bit/s] (0: unpaced, lockstep)."""
        self.fd, self.baud = fd, baud
        self.free_at = 0.0  # [s] monotonic time the UART is idle again
        self.sent = 0
        self.dropped = 0
        self.overflowed = 0  # bytes the host had no room for
        self.pending: bytes | None = None  # the newest STATE, waiting for the UART

    def write(self, frames: Sequence[bytes], now: float, droppable: bool = True) -> None:
        """Write ``frames``; with ``droppable`` the last one is a STATE that may wait."""
        if droppable and frames:
            self.write(frames[:-1], now, droppable=False)
            if self.baud and now < self.free_at:
                self.dropped += self.pending is not None
                self.pending = frames[-1]
                return
            frames = frames[-1:]
        self._send(b''.join(frames), len(frames), now)

    def flush(self, now: float) -> None:
        """Send the waiting STATE if the UART is free.

        On the wire it starts when the UART became free (the hardware shifts the next
        byte out at once), however late this process gets to write it.
        """
        if self.pending is not None and now >= self.free_at:
            data, self.pending = self.pending, None
            self._send(data, 1, self.free_at)

    def wake_at(self) -> float:
        """When :meth:`flush` has something to do [s, monotonic] (inf: nothing waits)."""
        return self.free_at if self.pending is not None else float('inf')

    def _send(self, data: bytes, frames: int, now: float) -> None:
        if not data:
            return
        try:
            written = os.write(self.fd, data)
        except BlockingIOError:
            written = 0
        self.overflowed += len(data) - written
        self.sent += frames
        if self.baud:
            self.free_at = max(now, self.free_at) + len(data) * 10.0 / self.baud


def open_pty(link: str | None) -> tuple[int, int, str]:
    """A raw pty: (master fd, slave fd kept open, slave path); linked at ``link``."""
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    path = os.ttyname(slave)
    if link:
        target = Path(link)
        if target.is_symlink() or target.exists():
            target.unlink()
        target.symlink_to(path)
    return master, slave, path


def run(mcu: Mcu, writer: PacedWriter, mode: str, stop: list[bool]) -> None:
    """Serve the MCU on the writer's fd until ``stop[0]`` (or a socket's host hangs up)."""
    period = mcu.config.period_us * 1e-6
    master = writer.fd
    next_tick = time.monotonic() + period
    while not stop[0]:
        wake = min(next_tick, writer.wake_at())
        timeout = max(0.0, wake - time.monotonic()) if mode == 'realtime' else 0.1
        ready, _, _ = select.select([master], [], [], timeout)
        now = time.monotonic()
        if ready:
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                data = b''
            except OSError:  # no one has the pty open: wait for the next host
                time.sleep(0.01)
                continue
            if not data:  # a socket's host hung up (a pty with no host raises above)
                return
            answers = mcu.receive(data)
            writer.write(answers, now, droppable=False)
            if mode == 'lockstep':
                if mcu.greeted:  # each handshake: the STATE of now, as the firmware's
                    writer.write([mcu.state_frame()], now, droppable=False)
                if mcu.new_command:
                    writer.write(mcu.tick(), now, droppable=False)
                elif mcu.polled:
                    writer.write([mcu.state_frame()], now, droppable=False)
        writer.flush(now)
        if mode == 'realtime' and now >= next_tick:
            frames = mcu.tick() if mcu.ready else []
            writer.write(frames, now)
            next_tick += period
            if now - next_tick > 0.1:  # a long stall: the clock restarts, not catches up
                next_tick = now + period


def serve_tcp(mcu: Mcu, options: argparse.Namespace, baud: int, stop: list[bool]
              ) -> PacedWriter:
    """Serve one host at a time on 127.0.0.1 (never another address); the last writer."""
    server = socket.create_server(('127.0.0.1', options.tcp))
    server.settimeout(0.1)
    print(f'anat_mcu_emulator: {options.mode}, {mcu.n} joints, period '
          f'{options.period_us} us, on socket://127.0.0.1:{server.getsockname()[1]}',
          flush=True)
    writer = PacedWriter(-1, baud)
    try:
        while not stop[0]:
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            with conn:
                conn.setblocking(False)
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                counts = (writer.dropped, writer.overflowed)
                writer = PacedWriter(conn.fileno(), baud)
                writer.dropped, writer.overflowed = counts
                run(mcu, writer, options.mode, stop)
    finally:
        server.close()
    return writer


def options_parser() -> argparse.ArgumentParser:
    """The command line; the firmware's settings default to :class:`McuConfig`'s."""
    parser = argparse.ArgumentParser(prog='anat_mcu_emulator', description=__doc__.split(
        '\n\n')[0])
    parser.add_argument('--mode', choices=MODES, default='realtime')
    parser.add_argument('--link', help='also reach the pty at this path (a symlink)')
    parser.add_argument('--tcp', type=int, default=None, metavar='PORT',
                        help='serve on 127.0.0.1:PORT instead of a pty (socket:// URL)')
    parser.add_argument('--baud', type=int, default=1_000_000,
                        help='UART rate the output is paced at in real time [bit/s]')
    firmware = McuConfig()  # the firmware's settings: the options' defaults
    parser.add_argument('--period-us', type=int, default=firmware.period_us,
                        help=f'control tick [us] (default {firmware.period_us})')
    parser.add_argument('--command-timeout', type=float, default=firmware.command_timeout,
                        help='watchdog: a COMMAND at least this often [s] (default '
                        f'{firmware.command_timeout:g})')
    parser.add_argument('--on-command-loss', choices=ON_COMMAND_LOSS,
                        default=firmware.on_command_loss)
    parser.add_argument('--ideal', action='store_true',
                        help='an exact actuator chain (for comparisons with the mock plant)')
    parser.add_argument('--seed', type=int, default=0, help='of the current sensor noise')
    parser.add_argument('--initial-positions', type=float, nargs='+',
                        help='joint positions at power-up [m, rad] (default mid-range)')
    return parser


def main(args: Sequence[str] | None = None) -> int:
    """Parse the options, open the pty, serve it."""
    options = options_parser().parse_args(args)
    try:
        anat = load_model()
        q0 = (anat.neutral() if options.initial_positions is None
              else np.asarray(options.initial_positions, dtype=float))
        if q0.shape != (anat.nq,):
            raise AnatError(f'--initial-positions needs {anat.nq} values')
        config = McuConfig(period_us=options.period_us,
                           command_timeout=options.command_timeout,
                           on_command_loss=options.on_command_loss)
        mcu = Mcu(anat, Plant(anat.model), PlantState(q0, np.zeros(anat.nq)), config,
                  ideal=options.ideal, rng=np.random.default_rng(options.seed))
        if options.baud <= 0:
            raise AnatError(f'--baud = {options.baud} must be > 0')
    except AnatError as exc:
        print(f'anat_mcu_emulator: {exc}', file=sys.stderr)
        return 2
    stop = [False]

    def _stop(*_: object) -> None:
        stop[0] = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    baud = options.baud if options.mode == 'realtime' else 0
    if options.tcp is not None:
        writer = serve_tcp(mcu, options, baud, stop)
    else:
        master, slave, path = open_pty(options.link)
        print(f'anat_mcu_emulator: {options.mode}, {anat.nq} joints, period '
              f'{options.period_us} us, on {path}', flush=True)
        writer = PacedWriter(master, baud)
        try:
            run(mcu, writer, options.mode, stop)
        finally:
            if options.link and Path(options.link).is_symlink():
                Path(options.link).unlink()
            os.close(master)
            os.close(slave)
    c = mcu.counts
    print(f'anat_mcu_emulator: {c.ticks} ticks, {c.commands} commands, {c.naks} NAKs, '
          f'{c.watchdog_trips} watchdog trips; {writer.dropped} frames dropped at the baud '
          f'rate, {writer.overflowed} bytes the host had no room for', flush=True)
    return 0


def cli() -> None:
    """The console script ``anat_mcu_emulator``."""
    sys.exit(main())


if __name__ == '__main__':
    cli()
