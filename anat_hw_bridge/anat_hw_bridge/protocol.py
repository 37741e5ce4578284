"""The microcontroller link of PROTOCOL.md: frames, their codec and a resyncing decoder.

Pure (no rclpy, no serial port): the bridge node, the emulated microcontroller and the
tests share it, and the firmware implements the same bytes in C. A frame on the wire is
COBS(payload) followed by a 0x00 delimiter; the payload is

    type (u8) | seq (u8) | body | CRC-16/CCITT-FALSE of type..body (u16, little endian)

Every body is fixed-size for a given number of joints n (announced in the handshake),
little endian. Units of the fixed-point fields come from the handshake (IDENT): torque
in ``torque_lsb`` uN or uN.m, current in ``current_lsb`` uA, velocity in
``velocity_lsb`` counts/s, positions in encoder counts.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from typing import ClassVar

from cobs import cobs

from anat_description.errors import ProtocolError

#: This document's protocol version (HELLO and IDENT carry it).
PROTOCOL_VERSION = 1
#: The largest payload (type .. CRC) a frame may have: the ATmega16 has 1 KiB of SRAM
#: and a 128-byte receive ring; IDENT for 7 joints is the largest at 89 bytes.
MAX_PAYLOAD = 96
#: A COBS-encoded payload of up to 254 bytes grows by one byte; the delimiter adds one.
MAX_FRAME = MAX_PAYLOAD + 2
MAX_JOINTS = 7
DELIMITER = b'\x00'

# Message types: host -> MCU below 0x80, MCU -> host from 0x80.
HELLO, COMMAND, HEARTBEAT, RESET = 0x01, 0x10, 0x12, 0x13
IDENT, STATE, FAULT, NAK = 0x81, 0x90, 0x91, 0x92

# COMMAND flags, STATE status bits, RESET bits.
ENABLE, ESTOP = 0x01, 0x02
ST_ENABLED, ST_ESTOP, ST_WATCHDOG, ST_FAULT = 0x01, 0x02, 0x04, 0x08
RESET_ESTOP, RESET_FAULTS = 0x01, 0x02
# NAK reasons.
NAK_CRC, NAK_LENGTH, NAK_TYPE, NAK_VERSION, NAK_NOT_READY = 1, 2, 3, 4, 5
NAK_REASONS = {NAK_CRC: 'CRC error', NAK_LENGTH: 'wrong length for its type',
               NAK_TYPE: 'unknown type', NAK_VERSION: 'protocol version mismatch',
               NAK_NOT_READY: 'no handshake yet'}
# FAULT codes.
FAULT_OVERCURRENT, FAULT_ENCODER, FAULT_DRIVER, FAULT_WATCHDOG = 1, 2, 3, 4


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0).

    ``binascii.crc_hqx`` with init 0xFFFF is exactly it; check value of b'123456789' is
    0x29B1.
    """
    return binascii.crc_hqx(data, 0xFFFF)


# Messages ----------------------------------------------------------------------
@dataclass(frozen=True)
class Hello:
    """Host -> MCU at connect: the protocol version the host speaks."""

    TYPE: ClassVar[int] = HELLO
    version: int = PROTOCOL_VERSION


@dataclass(frozen=True)
class JointScaling:
    """One joint's fixed-point units, from IDENT.

    ``prismatic``: counts per metre (else counts per revolution); ``torque_lsb`` [uN or
    uN.m] per LSB of a commanded torque; ``current_lsb`` [uA]; ``velocity_lsb``
    [counts/s].
    """

    prismatic: bool
    counts_per_unit: int
    torque_lsb: int
    current_lsb: int
    velocity_lsb: int


@dataclass(frozen=True)
class Ident:
    """MCU -> host, the answer to HELLO: what the firmware is and how it scales."""

    TYPE: ClassVar[int] = IDENT
    version: int
    firmware_id: int
    period_us: int  # the MCU's control period [us]
    joints: tuple[JointScaling, ...]


@dataclass(frozen=True)
class Command:
    """Host -> MCU: per-joint torque (fixed point, see JointScaling) and the flags."""

    TYPE: ClassVar[int] = COMMAND
    flags: int
    torque: tuple[int, ...]


@dataclass(frozen=True)
class Heartbeat:
    """Host -> MCU: the link is alive (it is not a command: the watchdog ignores it)."""

    TYPE: ClassVar[int] = HEARTBEAT


@dataclass(frozen=True)
class Reset:
    """Host -> MCU: clear the latched e-stop (RESET_ESTOP) and/or faults (RESET_FAULTS)."""

    TYPE: ClassVar[int] = RESET
    what: int


@dataclass(frozen=True)
class JointReading:
    """One joint in STATE: encoder count, velocity [velocity_lsb], current [current_lsb]."""

    count: int
    velocity: int
    current: int


@dataclass(frozen=True)
class State:
    """MCU -> host every MCU tick: the sensors, the echoed command seq, the status."""

    TYPE: ClassVar[int] = STATE
    command_seq: int  # seq of the last valid command the MCU applied
    tick: int  # MCU control periods since boot (u32, wraps)
    status: int  # ST_* bits
    fault_mask: int  # bit i: joint i has a fault (details in a FAULT frame)
    joints: tuple[JointReading, ...]


@dataclass(frozen=True)
class Fault:
    """MCU -> host: a fault raised (code FAULT_*, the joint or 0xFF, a value)."""

    TYPE: ClassVar[int] = FAULT
    code: int
    joint: int
    value: int


@dataclass(frozen=True)
class Nak:
    """MCU -> host: a frame refused (reason NAK_*), with its seq and type if known."""

    TYPE: ClassVar[int] = NAK
    reason: int
    seq: int
    type: int


Message = Hello | Ident | Command | Heartbeat | Reset | State | Fault | Nak

_JOINT_SCALING = struct.Struct('<BIHHH')  # prismatic, counts/unit, torque, current, vel
_JOINT_READING = struct.Struct('<ihh')  # count, velocity, current
_IDENT_HEAD = struct.Struct('<BBIH')  # version, n, firmware id, period
_STATE_HEAD = struct.Struct('<BIBB')  # command seq, tick, status, fault mask


def body_size(kind: int, n: int) -> int:
    """The fixed body size [bytes] of message ``kind`` for ``n`` joints."""
    sizes = {HELLO: 1, COMMAND: 1 + 4 * n, HEARTBEAT: 0, RESET: 1,
             IDENT: _IDENT_HEAD.size + _JOINT_SCALING.size * n,
             STATE: _STATE_HEAD.size + _JOINT_READING.size * n, FAULT: 4, NAK: 3}
    if kind not in sizes:
        raise ProtocolError(f'unknown message type 0x{kind:02x}')
    return sizes[kind]


def wire_size(kind: int, n: int) -> int:
    """Bytes on the wire of one frame of ``kind`` for ``n`` joints (COBS + delimiter)."""
    payload = 2 + body_size(kind, n) + 2
    return payload + payload // 254 + 1 + 1


def _body(msg: Message) -> bytes:
    if isinstance(msg, Hello):
        return struct.pack('<B', msg.version)
    if isinstance(msg, Command):
        return struct.pack(f'<B{len(msg.torque)}i', msg.flags, *msg.torque)
    if isinstance(msg, Heartbeat):
        return b''
    if isinstance(msg, Reset):
        return struct.pack('<B', msg.what)
    if isinstance(msg, Ident):
        return _IDENT_HEAD.pack(msg.version, len(msg.joints), msg.firmware_id,
                                msg.period_us) + b''.join(
            _JOINT_SCALING.pack(int(j.prismatic), j.counts_per_unit, j.torque_lsb,
                                j.current_lsb, j.velocity_lsb) for j in msg.joints)
    if isinstance(msg, State):
        return _STATE_HEAD.pack(msg.command_seq, msg.tick, msg.status, msg.fault_mask) + \
            b''.join(_JOINT_READING.pack(j.count, j.velocity, j.current) for j in msg.joints)
    if isinstance(msg, Fault):
        return struct.pack('<BBh', msg.code, msg.joint, msg.value)
    if isinstance(msg, Nak):
        return struct.pack('<BBB', msg.reason, msg.seq, msg.type)
    raise ProtocolError(f'not a message: {msg!r}')


def encode(msg: Message, seq: int) -> bytes:
    """The frame of ``msg`` with sequence number ``seq`` (0..255), delimiter included.

    Raises ProtocolError for a field out of its range (struct's own check) or a frame
    longer than MAX_PAYLOAD.
    """
    try:
        payload = struct.pack('<BB', msg.TYPE, seq) + _body(msg)
    except struct.error as exc:
        raise ProtocolError(f'{type(msg).__name__} does not fit its fields: {exc}') from None
    payload += struct.pack('<H', crc16(payload))
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f'{type(msg).__name__} payload of {len(payload)} bytes is over '
                            f'{MAX_PAYLOAD}')
    return cobs.encode(payload) + DELIMITER


def decode_payload(payload: bytes, n: int | None) -> tuple[Message, int]:
    """(message, seq) of one unstuffed payload; ``n`` joints (None: only HELLO/IDENT).

    Raises ProtocolError naming the reason (CRC, length, type, version of fields).
    """
    if len(payload) < 4:
        raise ProtocolError(f'frame of {len(payload)} bytes is shorter than 4', NAK_LENGTH)
    if crc16(payload[:-2]) != struct.unpack_from('<H', payload, len(payload) - 2)[0]:
        raise ProtocolError('CRC mismatch', NAK_CRC)
    kind, seq = payload[0], payload[1]
    body = payload[2:-2]
    if kind == IDENT and len(body) >= _IDENT_HEAD.size:
        count = body[1]
        if not 1 <= count <= MAX_JOINTS:
            raise ProtocolError(f'IDENT announces {count} joints (1..{MAX_JOINTS})',
                                NAK_LENGTH)
        n_here = count
    elif kind in (HELLO, IDENT, HEARTBEAT, RESET, FAULT, NAK):
        n_here = n or 0
    elif n is None:
        raise ProtocolError(f'type 0x{kind:02x} before the handshake', NAK_NOT_READY)
    else:
        n_here = n
    try:
        size = body_size(kind, n_here)
    except ProtocolError:
        raise ProtocolError(f'unknown type 0x{kind:02x}', NAK_TYPE) from None
    if len(body) != size:
        raise ProtocolError(f'type 0x{kind:02x} with a body of {len(body)} bytes, expected '
                            f'{size}', NAK_LENGTH)
    return _message(kind, body, n_here), seq


def _message(kind: int, body: bytes, n: int) -> Message:
    if kind == HELLO:
        return Hello(body[0])
    if kind == COMMAND:
        flags, *torque = struct.unpack(f'<B{n}i', body)
        return Command(flags, tuple(torque))
    if kind == HEARTBEAT:
        return Heartbeat()
    if kind == RESET:
        return Reset(body[0])
    if kind == IDENT:
        version, count, firmware, period = _IDENT_HEAD.unpack_from(body)
        joints = tuple(JointScaling(bool(p), c, t, i, v) for p, c, t, i, v in (
            _JOINT_SCALING.unpack_from(body, _IDENT_HEAD.size + k * _JOINT_SCALING.size)
            for k in range(count)))
        return Ident(version, firmware, period, joints)
    if kind == STATE:
        command_seq, tick, status, mask = _STATE_HEAD.unpack_from(body)
        readings = tuple(JointReading(*_JOINT_READING.unpack_from(
            body, _STATE_HEAD.size + k * _JOINT_READING.size)) for k in range(n))
        return State(command_seq, tick, status, mask, readings)
    if kind == FAULT:
        return Fault(*struct.unpack('<BBh', body))
    return Nak(*struct.unpack('<BBB', body))


@dataclass
class DecoderCounts:
    """What a decoder saw: frames, CRC errors, other refused frames, resyncs, bytes."""

    frames: int = 0
    crc_errors: int = 0
    refused: int = 0
    resyncs: int = 0  # bytes discarded to find the next frame (oversized runs)
    bytes: int = 0


class FrameDecoder:
    """Bytes in any pieces -> (message, seq) in order; never raises on bad input.

    A frame ends at each 0x00. A run longer than MAX_FRAME without one is discarded up
    to the next delimiter (a resync); a frame that fails COBS, its CRC, its length or
    its type is counted and dropped, with the reason kept in ``last_error``. ``n`` is
    the number of joints (None until the handshake: only HELLO and IDENT decode; an
    IDENT sets it).
    """

    def __init__(self, n: int | None = None) -> None:
        """Empty, with ``n`` joints (or none known yet)."""
        self.n = n
        self.buffer = bytearray()
        self.discarding = False
        self.counts = DecoderCounts()
        self.last_error: ProtocolError | None = None
        #: (NAK reason, seq, type) of each frame refused since the owner last cleared
        #: it: what an MCU answers with NAK.
        self.refusals: list[tuple[int, int, int]] = []

    def feed(self, data: bytes) -> list[tuple[Message, int]]:
        """Decode every complete frame in the bytes so far."""
        self.counts.bytes += len(data)
        out: list[tuple[Message, int]] = []
        start = 0
        while True:
            end = data.find(0, start)
            chunk = data[start:] if end < 0 else data[start:end]
            if not self.discarding:
                self.buffer += chunk
                if len(self.buffer) > MAX_FRAME:
                    self.counts.resyncs += 1
                    self.buffer.clear()
                    self.discarding = True
            if end < 0:
                return out
            frame, self.discarding = bytes(self.buffer), False
            self.buffer.clear()
            start = end + 1
            if frame:
                decoded = self._frame(frame)
                if decoded is not None:
                    out.append(decoded)

    def _frame(self, stuffed: bytes) -> tuple[Message, int] | None:
        try:
            payload = cobs.decode(stuffed)
        except cobs.DecodeError as exc:
            self._refuse(ProtocolError(f'COBS: {exc}', NAK_LENGTH))
            return None
        try:
            decoded = decode_payload(payload, self.n)
        except ProtocolError as exc:
            # A frame whose CRC holds names its seq and type in the refusal; a CRC
            # failure names neither (its bytes are not to be trusted).
            trusted = exc.reason != NAK_CRC and len(payload) >= 4
            self._refuse(exc, (payload[1], payload[0]) if trusted else (0, 0))
            return None
        self.counts.frames += 1
        if isinstance(decoded[0], Ident) and self.n is None:
            self.n = len(decoded[0].joints)  # the frames after it in the same read decode
        return decoded

    def _refuse(self, exc: ProtocolError, header: tuple[int, int] = (0, 0)) -> None:
        if exc.reason == NAK_CRC:
            self.counts.crc_errors += 1
        else:
            self.counts.refused += 1
        self.last_error = exc
        self.refusals.append((exc.reason or NAK_LENGTH, *header))
