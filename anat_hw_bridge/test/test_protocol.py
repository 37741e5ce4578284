"""The microcontroller link's frames: round trips, PROTOCOL.md's test vectors, garbage."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anat_description.errors import ProtocolError
from anat_hw_bridge import protocol as p

DOC = Path(__file__).resolve().parents[1] / 'PROTOCOL.md'

#: The IDENT of the emulator's 5-joint ANAT (PROTOCOL.md, "Test vectors").
IDENT5 = p.Ident(1, 0x414E4154, 1000, (
    p.JointScaling(True, 200000, 10000, 1000, 64),
    *[p.JointScaling(False, 409600, 1000, 1000, 64)] * 4))
#: The messages of PROTOCOL.md's test vectors, by name, with their seq.
VECTORS: dict[str, tuple[p.Message, int]] = {
    'HELLO': (p.Hello(), 0),
    'IDENT': (IDENT5, 0),
    'COMMAND': (p.Command(p.ENABLE, (6278, 25, 15, 5, 0)), 7),
    'STATE': (p.State(7, 123456, p.ST_ENABLED, 0, (
        p.JointReading(50000, 0, 2500), p.JointReading(68266, 10, 120),
        p.JointReading(-34133, -5, 80), p.JointReading(-34133, 0, 40),
        p.JointReading(-34133, 0, 10))), 42),
    'HEARTBEAT': (p.Heartbeat(), 3),
    'RESET': (p.Reset(p.RESET_ESTOP), 9),
    'FAULT': (p.Fault(p.FAULT_OVERCURRENT, 1, 1234), 5),
    'NAK': (p.Nak(p.NAK_CRC, 8, p.COMMAND), 6),
}


def documented_vectors() -> dict[str, bytes]:
    """The frames PROTOCOL.md lists, as bytes: lines '`NAME`: `xx xx ...`'."""
    text = DOC.read_text(encoding='utf-8')
    return {name: bytes.fromhex(hexes) for name, hexes in
            re.findall(r'^- `([A-Z]+)` \(seq \d+\): `([0-9a-f ]+)`', text, re.MULTILINE)}


def test_crc_is_ccitt_false():
    """The catalogue's check value of CRC-16/CCITT-FALSE (IBM-3740)."""
    assert p.crc16(b'123456789') == 0x29B1


def test_the_document_vectors_are_what_the_code_produces_and_parses():
    """PROTOCOL.md's bytes are exactly what encode() gives, and decode() gives back."""
    vectors = documented_vectors()
    assert set(vectors) == set(VECTORS)
    for name, (msg, seq) in VECTORS.items():
        assert p.encode(msg, seq) == vectors[name], name
        n = None if name in ('HELLO', 'IDENT') else 5
        assert p.FrameDecoder(n).feed(vectors[name]) == [(msg, seq)], name


@pytest.mark.parametrize('n', [1, 5, 7])
def test_every_type_round_trips_with_its_fixed_size(n):
    """Encode -> decode is the identity; each frame has the size PROTOCOL.md gives."""
    msgs = [p.Hello(), p.Ident(1, 7, 1000, (IDENT5.joints[1],) * n),
            p.Command(p.ENABLE | p.ESTOP, tuple(range(-n, 0))), p.Heartbeat(),
            p.Reset(p.RESET_ESTOP | p.RESET_FAULTS),
            p.State(255, 2**32 - 1, p.ST_WATCHDOG, 1, (p.JointReading(-2**31, -32768,
                                                                      32767),) * n),
            p.Fault(p.FAULT_ENCODER, 3, -1), p.Nak(p.NAK_TYPE, 1, 0x55)]
    decoder = p.FrameDecoder(n)
    for seq, msg in enumerate(msgs):
        frame = p.encode(msg, seq)
        assert len(frame) == p.wire_size(msg.TYPE, n) <= p.MAX_FRAME
        assert frame.count(0) == 1 and frame[-1] == 0
        assert decoder.feed(frame) == [(msg, seq)]


def test_out_of_range_fields_are_refused_by_the_encoder():
    """A torque past i32 or a seq past u8 is an error, not a wrapped value."""
    with pytest.raises(ProtocolError, match='does not fit'):
        p.encode(p.Command(0, (2**31, 0, 0, 0, 0)), 0)
    with pytest.raises(ProtocolError, match='does not fit'):
        p.encode(p.Heartbeat(), 256)


def test_frames_of_the_wrong_length_type_or_before_the_handshake_are_refused():
    """Each refusal is counted with its NAK reason; nothing raises."""
    cases = [
        (p.encode(p.Command(0, (1, 2, 3)), 0), 5, p.NAK_LENGTH),  # 3 torques for 5
        (p.encode(p.State(0, 0, 0, 0, ()), 0), 5, p.NAK_LENGTH),
        (p.encode(p.Command(0, (0,) * 5), 0), None, p.NAK_NOT_READY),
    ]
    bogus = bytes([0x55, 0]) + b'\x01'
    bogus += p.crc16(bogus).to_bytes(2, 'little')
    from cobs import cobs
    cases.append((cobs.encode(bogus) + b'\x00', 5, p.NAK_TYPE))
    for frame, n, reason in cases:
        decoder = p.FrameDecoder(n)
        assert decoder.feed(frame) == []
        assert decoder.counts.refused == 1 and decoder.last_error is not None
        assert decoder.last_error.reason == reason, decoder.last_error


# Property tests ---------------------------------------------------------------
def state(n: int) -> st.SearchStrategy[p.State]:
    """Any STATE for ``n`` joints."""
    reading = st.builds(p.JointReading, st.integers(-2**31, 2**31 - 1),
                        st.integers(-32768, 32767), st.integers(-32768, 32767))
    return st.builds(p.State, st.integers(0, 255), st.integers(0, 2**32 - 1),
                     st.integers(0, 255), st.integers(0, 255),
                     st.tuples(*[reading] * n))


def command(n: int) -> st.SearchStrategy[p.Command]:
    """Any COMMAND for ``n`` joints."""
    return st.builds(p.Command, st.integers(0, 255),
                     st.tuples(*[st.integers(-32768, 32767)] * n))


MESSAGES = st.one_of(state(5), command(5), st.just(p.Heartbeat()),
                     st.builds(p.Fault, st.integers(0, 255), st.integers(0, 255),
                               st.integers(-32768, 32767)))
FRAMES = st.lists(st.tuples(MESSAGES, st.integers(0, 255)), min_size=1, max_size=8)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_garbage_never_raises_and_never_decodes_into_a_frame_that_was_not_sent(data):
    """Random bytes: no exception; whatever decodes has a good CRC and exact length."""
    decoder = p.FrameDecoder(5)
    for msg, seq in decoder.feed(data):
        assert p.FrameDecoder(5).feed(p.encode(msg, seq)) == [(msg, seq)]
    assert decoder.counts.bytes == len(data)


@settings(max_examples=200, deadline=None)
@given(FRAMES, st.lists(st.integers(1, 40), min_size=1, max_size=20))
def test_frames_split_and_glued_in_any_pieces_decode_in_order(frames, cuts):
    """The same frames come out however the bytes are split across reads."""
    wire = b''.join(p.encode(m, s) for m, s in frames)
    decoder, out, i, k = p.FrameDecoder(5), [], 0, 0
    while i < len(wire):
        step = cuts[k % len(cuts)]
        out += decoder.feed(wire[i:i + step])
        i, k = i + step, k + 1
    assert out == frames
    assert decoder.counts.crc_errors == decoder.counts.refused == 0


@settings(max_examples=300, deadline=None)
@given(FRAMES, st.data())
def test_a_flipped_bit_loses_at_most_its_frame_and_the_decoder_resyncs(frames, data):
    """One bit flipped anywhere: its frame is lost, never altered; the others decode.

    (A flip that makes or unmakes a delimiter can take a neighbour with it.)
    """
    encoded = [p.encode(m, s) for m, s in frames]
    wire = bytearray(b''.join(encoded))
    bit = data.draw(st.integers(0, 8 * len(wire) - 1))
    wire[bit // 8] ^= 1 << (bit % 8)
    decoder = p.FrameDecoder(5)
    out = decoder.feed(bytes(wire))
    for item in out:
        assert item in frames  # nothing corrupted gets through
    assert len(out) >= len(frames) - 2
    hit = next(k for k in range(len(encoded)) if bit // 8 < sum(map(len, encoded[:k + 1])))
    survivors = [f for k, f in enumerate(frames) if abs(k - hit) > 1]
    assert all(f in out for f in survivors)


@settings(max_examples=200, deadline=None)
@given(FRAMES, st.data())
def test_a_truncated_frame_is_dropped_and_the_next_one_decodes(frames, data):
    """A frame cut short (its tail lost, the delimiter kept) never decodes."""
    encoded = [p.encode(m, s) for m, s in frames]
    k = data.draw(st.integers(0, len(encoded) - 1))
    cut = data.draw(st.integers(1, len(encoded[k]) - 2))
    encoded[k] = encoded[k][:cut] + b'\x00'
    out = p.FrameDecoder(5).feed(b''.join(encoded))
    assert out == [f for j, f in enumerate(frames) if j != k]


def test_an_oversized_run_is_a_resync_not_a_frame():
    """More than MAX_FRAME bytes without a delimiter: discarded up to the next one."""
    decoder = p.FrameDecoder(5)
    good = p.encode(p.Heartbeat(), 1)
    assert decoder.feed(b'\x01' * 500 + b'\x00' + good) == [(p.Heartbeat(), 1)]
    assert decoder.counts.resyncs == 1
