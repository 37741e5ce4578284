"""``anat_firmware_sim``: the ANAT's C firmware under simavr, with the robot behind it.

It starts the simavr harness (``firmware/build/anat_simavr``: the hub and one joint
ATmega16 per joint, cycle for cycle, the hub's UART on a pty) and serves it the physics
over two pipes: each step of ``--step-us`` the harness sends every joint's PWM duty
(averaged over the step from the timer registers and the DIR pin) and gets back the
encoder count and the current sensor's ADC count at the step's end, from the same plant
core and actuator model the emulator uses (:class:`FirmwarePlant`). The bridge node
opens the pty (its path is printed and linked at ``--link``) as it opens a real board's
serial port.

    anat_firmware_sim [--link PATH] [--mode lockstep|realtime] [--initial-positions Q..]
                      [--step-us US] [--seed S] [--trace FILE] [--profile FILE]
                      [--firmware-dir DIR]

``--mode lockstep``: the harness runs until the hub has sent a STATE and waits for the
host's next frame (deterministic: the same run gives the same bytes); ``realtime``:
paced to the wall clock. SIGINT and SIGTERM end it; the harness prints its figures
(``anat_simavr: {json}``: cycles, each core's load, the lag) and the link is removed.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from anat_description.errors import AnatError, ConfigError
from anat_description.model import AnatModel, load_model
from anat_hw_bridge.actuator import Actuator, anat_drives
from anat_hw_bridge.plant import Plant, PlantState

MODES = ('lockstep', 'realtime')
#: The harness's and the firmwares' files in a firmware build folder.
BUILD_FILES = ('anat_simavr', 'hub.elf', 'joint.elf')


class FirmwarePlant:
    """The robot behind the simulated drives: duty cycles in, encoders and ADC out.

    Per step: the drive's torque from each joint's duty at the true velocity (the
    H-bridge and the motor, :meth:`Actuator.drive`), one plant step, then the encoder
    counts and the current sensor's ADC counts (seeded noise with ``rng``). Pure (no
    clock, no process).
    """

    def __init__(self, anat: AnatModel, plant: Plant, state: PlantState,
                 rng: np.random.Generator | None = None) -> None:
        """The robot at ``state``, at rest, no current."""
        self.anat, self.plant, self.state, self.rng = anat, plant, state, rng
        self.actuator = Actuator(anat_drives(anat.prismatic()))
        self.current = np.zeros(anat.nq)  # [A]
        self.torque = np.zeros(anat.nq)  # [N, N.m] the drives' last

    def readings(self) -> tuple[np.ndarray, np.ndarray]:
        """(encoder counts, ADC counts) of the present state, as integers."""
        counts = self.actuator.counts(self.state.q).astype(np.int64)
        return counts, self.actuator.adc_counts(self.current, self.rng)

    def step(self, duty: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Hold each joint's ``duty`` in [-1, 1] for ``dt`` [s]; the readings after it."""
        duty = np.clip(np.nan_to_num(np.asarray(duty, dtype=float)), -1.0, 1.0)
        self.torque, self.current = self.actuator.drive(duty, self.state.v)
        self.state = self.plant.step(self.state, self.plant.saturate(self.torque), dt)
        return self.readings()


def harness_figures(log: str) -> dict[str, Any]:
    """The harness's closing figures (its last ``anat_simavr: {json}`` line) from a log.

    Raises ValueError when there are none (the harness did not end cleanly).
    """
    for line in reversed(log.splitlines()):
        if line.startswith('anat_simavr: {'):
            figures: dict[str, Any] = json.loads(line.split(': ', 1)[1])
            return figures
    raise ValueError('no anat_simavr figures in the log')


#: The MCUs' clock [Hz] (firmware/common/board.h, ANAT_F_CPU): the trace's time unit.
F_CPU = 16_000_000
#: The columns of each joint in a ``--trace`` row, after the step's end [cycles].
TRACE_COLUMNS = ('firmware_count', 'replayed_count', 'plant_count', 'duty', 'ocr1a', 'dir',
                 'com1a1', 'status')
#: Bits of a joint's drive status (board.h, JS_*).
JS_ENABLED, JS_HOLDING = 0x01, 0x02


def read_trace(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A ``--trace`` CSV: (each step's end [s of MCU time], [step, joint, column] values)."""
    rows = np.loadtxt(path, delimiter=',', ndmin=2)
    return rows[:, 0] / F_CPU, rows[:, 1:].reshape(len(rows), -1, len(TRACE_COLUMNS))


def command_loss(path: Path, gone_s: float, counts_per_unit: np.ndarray) -> dict[str, Any]:
    """How every joint took its command-loss reaction after the host went, from a trace.

    ``gone_s`` [s of MCU time]: when the host fell silent (the harness's ``host_gone_s``).
    Returns ``enabled_before`` (each joint applied the host's torque at the last step
    before), ``hold_after_s`` (per joint: from ``gone_s`` to its first step holding, None
    if it never held), ``held_on`` (it held at every step after that), ``moved`` [m, rad]
    (per joint, the most the firmware's count moved from its last value before) and
    ``ran_on_s`` (the MCU time traced after ``gone_s``).
    """
    t, cols = read_trace(path)
    before, after = t <= gone_s, t > gone_s
    status = cols[:, :, TRACE_COLUMNS.index('status')].astype(int)
    count = cols[:, :, TRACE_COLUMNS.index('firmware_count')]
    hold_after: list[float | None] = []
    held_on: list[bool] = []
    for j in range(cols.shape[1]):
        holding = t[after][(status[after, j] & JS_HOLDING) != 0]
        hold_after.append(float(holding[0] - gone_s) if holding.size else None)
        held_on.append(bool(holding.size) and bool(
            np.all(status[after, j][t[after] >= holding[0]] & JS_HOLDING)))
    moved = (np.abs(count[after] - count[before][-1]).max(axis=0) / counts_per_unit
             if after.any() and before.any() else np.full(cols.shape[1], np.nan))
    return {'enabled_before': [bool(s & JS_ENABLED) for s in status[before][-1]]
            if before.any() else [], 'hold_after_s': hold_after, 'held_on': held_on,
            'moved': moved.tolist(), 'ran_on_s': float(t[-1] - gone_s)}


def command_loss_failures(loss: dict[str, Any], timeout_s: float = 0.1,
                          pipeline_s: float = 0.003, joint1_move: float = 1e-3) -> list[str]:
    """What a :func:`command_loss` report shows going wrong (empty: every joint held).

    Each joint applied the host's torque, then held within the hub's ``timeout_s`` and
    ``pipeline_s`` (the pass under way when the watchdog trips, and the joint's place in
    the next) and kept holding; joint 1 moved less than ``joint1_move`` [m]; the MCUs ran
    on for at least 0.5 s.
    """
    failures = []
    if loss['ran_on_s'] < 0.5:
        failures.append(f"only {loss['ran_on_s']:.3f} s traced after the host went")
    if not loss['enabled_before'] or not all(loss['enabled_before']):
        failures.append(f"not every joint applied the host's torque: {loss['enabled_before']}")
    for j, (after, held) in enumerate(zip(loss['hold_after_s'], loss['held_on'], strict=True)):
        if after is None or after > timeout_s + pipeline_s:
            failures.append(f'joint {j + 1} held {after} s after the host went')
        elif not held:
            failures.append(f'joint {j + 1} stopped holding')
    if not loss['moved'][0] < joint1_move:
        failures.append(f"joint 1 moved {loss['moved'][0]:.2e} m")
    return failures


def repository_firmware() -> Path | None:
    """``firmware/build`` of the source tree this package runs from, if there is one."""
    for parent in Path(__file__).resolve().parents:
        if (parent / 'firmware' / 'Makefile').is_file():
            return parent / 'firmware' / 'build'
    return None


def firmware_dir(given: str | None) -> Path:
    """The build folder to use; ConfigError saying how to build it when it is missing."""
    folder = Path(given) if given else (Path(os.environ['ANAT_FIRMWARE_DIR'])
                                        if os.environ.get('ANAT_FIRMWARE_DIR')
                                        else repository_firmware())
    if folder is None:
        raise ConfigError('no firmware build folder: pass --firmware-dir (make -C firmware '
                          'builds it) or set ANAT_FIRMWARE_DIR')
    missing = [name for name in BUILD_FILES if not (folder / name).is_file()]
    if missing:
        raise ConfigError(f'{folder} lacks {missing}: run `make -C {folder.parent}` (it needs '
                          'gcc-avr, avr-libc and libsimavr-dev)')
    return folder


def symbols(elf: Path) -> list[tuple[int, str, str]]:
    """``elf``'s defined symbols (avr-nm): (address, kind, name) each."""
    nm = shutil.which('avr-nm')
    if nm is None:
        raise ConfigError('avr-nm not found: install gcc-avr (binutils-avr)')
    out = subprocess.run([nm, '--defined-only', str(elf)], check=True, capture_output=True,
                         text=True).stdout
    return [(int(a, 16), kind, name) for a, kind, name in
            (line.split() for line in out.splitlines() if len(line.split()) == 3)]


def symbol_address(elf: Path, name: str) -> int:
    """The SRAM address of ``name`` in ``elf``, as simavr's data space has it."""
    for address, _, symbol in symbols(elf):
        if symbol == name:
            return address & 0xFFFF
    raise ConfigError(f'{elf} has no symbol {name}')


def hub_profile(elf: Path, path: Path) -> dict[str, float]:
    """A ``--profile`` file: the hub's cycles per code symbol, as fractions of all of them.

    Each instruction address goes to the nearest code symbol at or before it (functions,
    and the labels of the interrupts in assembly: hub_isr.S names their parts), so a
    function the compiler inlined counts to its caller. Sorted, largest first; the
    fractions add up to the hub's load.
    """
    code = sorted((a, name) for a, kind, name in symbols(elf)
                  if kind in 'tT' and not name.startswith(('__trampolines', '__ctors',
                                                           '__dtors')))
    starts = np.array([a for a, _ in code])
    cycles: dict[str, int] = {}
    total = 0
    for line in path.read_text().splitlines():
        address, count = line.split()
        if address == 'total':
            total = int(count)
            continue
        k = int(np.searchsorted(starts, int(address, 16), side='right')) - 1
        name = code[k][1].split('.')[0] if k >= 0 else '?'  # on_frame.constprop.1
        cycles[name] = cycles.get(name, 0) + int(count)
    if total <= 0:
        raise ValueError(f'{path}: no total (the harness did not end cleanly)')
    return dict(sorted(((n, c / total) for n, c in cycles.items()), key=lambda x: -x[1]))


#: The hub's code by what it does (hub.c, hub_isr.S): the PC link (PROTOCOL.md: the
#: UART's interrupts and Timer1's poll of it, the frames' COBS and CRC-16, decoding and
#: building them) and the joints' (the SPI pass: Timer1's entry and its SPI part, the
#: exchanges' CRC-8, the commands out and the readings in). Anything else is 'other'.
HUB_PARTS = {
    'protocol': ('__vector_11', '__vector_12', 't1_uart', 'crc16', 'cobs_decode',
                 'send_payload', 'on_frame', 'receive', 'send_state', 'send_nak',
                 'send_fault', 'send_ident'),
    'spi_pass': ('__vector_6', 't1_spi', 'crc8', 'build_commands', 'on_exchanged'),
    'tick': ('__vector_3', 'on_tick'),
}


def hub_parts(profile: dict[str, float]) -> dict[str, float]:
    """A :func:`hub_profile` summed by :data:`HUB_PARTS`; the parts add up to the load.

    'other' is the rest: the main loop's wake-ups, the interrupt vectors' jumps.
    """
    parts = {part: 0.0 for part in (*HUB_PARTS, 'other')}
    for name, fraction in profile.items():
        part = next((p for p, names in HUB_PARTS.items() if name in names), 'other')
        parts[part] += fraction
    return parts


def serve(plant: FirmwarePlant, from_harness: int, to_harness: int, dt: float) -> int:
    """Answer the harness's steps until it closes its pipe; the number of steps."""
    n = plant.anat.nq
    request = struct.Struct(f'<Q{n}d')
    answer = struct.Struct('<' + 'iH' * n)

    def send(counts: np.ndarray, adc: np.ndarray) -> None:
        values = [int(v) for pair in zip(counts, adc, strict=True) for v in pair]
        os.write(to_harness, answer.pack(*values))

    send(*plant.readings())
    steps = 0
    buffer = b''
    while True:
        while len(buffer) < request.size:
            chunk = os.read(from_harness, 4096)
            if not chunk:
                return steps
            buffer += chunk
        _, *duty = request.unpack_from(buffer)
        buffer = buffer[request.size:]
        try:
            send(*plant.step(np.array(duty), dt))
        except BrokenPipeError:
            return steps
        steps += 1


def main(args: Sequence[str] | None = None) -> int:
    """Parse the options, start the harness, serve it the physics."""
    parser = argparse.ArgumentParser(prog='anat_firmware_sim',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('--mode', choices=MODES, default='lockstep')
    parser.add_argument('--link', help='also reach the pty at this path (a symlink)')
    parser.add_argument('--initial-positions', type=float, nargs='+',
                        help='joint positions at power-up [m, rad] (default mid-range)')
    parser.add_argument('--step-us', type=int, default=250,
                        help='physics step [us]: the duty averaged, the encoders replayed')
    parser.add_argument('--seed', type=int, default=0, help='of the current sensor noise')
    parser.add_argument('--trace', help='CSV, one row per step (the tests read it)')
    parser.add_argument('--profile', help="the hub's awake cycles per instruction, written "
                        'at the end (hub_profile reads it)')
    parser.add_argument('--firmware-dir', help='the firmware build (default: the source '
                        "tree's firmware/build, or ANAT_FIRMWARE_DIR)")
    options = parser.parse_args(args)
    try:
        folder = firmware_dir(options.firmware_dir)
        anat = load_model()
        q0 = (anat.neutral() if options.initial_positions is None
              else np.asarray(options.initial_positions, dtype=float))
        if q0.shape != (anat.nq,) or not np.all(np.isfinite(q0)):
            raise ConfigError(f'--initial-positions needs {anat.nq} finite values')
        if not 10 <= options.step_us <= 1000:
            raise ConfigError(f'--step-us = {options.step_us} must be in [10, 1000]')
        count_addr = symbol_address(folder / 'joint.elf', 'enc_count')
        status_addr = symbol_address(folder / 'joint.elf', 'status')
    except (AnatError, subprocess.CalledProcessError) as exc:
        print(f'anat_firmware_sim: {exc}', file=sys.stderr)
        return 2
    plant = FirmwarePlant(anat, Plant(anat.model), PlantState(q0, np.zeros(anat.nq)),
                          np.random.default_rng(options.seed))
    to_plant_r, to_plant_w = os.pipe()
    to_harness_r, to_harness_w = os.pipe()
    command = [str(folder / 'anat_simavr'), '--hub', str(folder / 'hub.elf'), '--joint',
               str(folder / 'joint.elf'), '--joints', str(anat.nq), '--mode', options.mode,
               '--step-us', str(options.step_us), '--plant-in', str(to_harness_r),
               '--plant-out', str(to_plant_w), '--count-addr', hex(count_addr),
               '--status-addr', hex(status_addr)]
    if options.link:
        command += ['--link', options.link]
    if options.trace:
        command += ['--trace', options.trace]
    if options.profile:
        command += ['--profile', options.profile]
    started: list[subprocess.Popen] = []
    stopping = False

    def _stop(*_: object) -> None:
        # Installed before the harness starts: a SIGTERM at any moment ends it cleanly
        # (it prints its figures), never this process alone.
        nonlocal stopping
        stopping = True
        if started and started[0].poll() is None:
            started[0].send_signal(signal.SIGTERM)

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    harness = subprocess.Popen(command, pass_fds=(to_harness_r, to_plant_w))
    started.append(harness)
    os.close(to_harness_r)
    os.close(to_plant_w)
    if stopping:
        _stop()
    try:
        serve(plant, to_plant_r, to_harness_w, options.step_us * 1e-6)
    finally:
        os.close(to_plant_r)
        os.close(to_harness_w)
        _stop()
        code = harness.wait()
    return 0 if code == 0 else 1


def cli() -> None:
    """The console script ``anat_firmware_sim``."""
    sys.exit(main())


if __name__ == '__main__':
    cli()
