"""Framing (COBS + CRC-16/CCITT-FALSE) against the shared vectors and as a stream decoder."""

import binascii
import random
from pathlib import Path

import pytest

from host.rig.framing import (
    MAX_ENCODED,
    MAX_PAYLOAD,
    CobsError,
    CrcError,
    FrameDecoder,
    FramingError,
    OversizeError,
    ShortFrameError,
    cobs_decode,
    cobs_encode,
    crc16_ccitt_false,
    decode_frame,
    encode_frame,
)

VECTORS = Path(__file__).parent / "vectors"
ERRORS = {"crc": CrcError, "cobs": CobsError, "short": ShortFrameError, "oversize": OversizeError}


def read_vectors(name):
    rows = []
    for number, line in enumerate((VECTORS / name).read_text().splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split(" ")
        assert len(fields) == 2, f"{name}:{number}: expected two fields"
        rows.append(tuple(fields))
    assert rows, f"{name} holds no vectors"
    return rows


def unhex(field):
    return b"" if field == "-" else bytes.fromhex(field)


def test_crc_check_value():
    assert crc16_ccitt_false(b"123456789") == 0x29B1


@pytest.mark.parametrize("data_hex, crc_hex", read_vectors("crc16.hex"))
def test_crc_vectors(data_hex, crc_hex):
    data = unhex(data_hex)
    assert crc16_ccitt_false(data) == int(crc_hex, 16)
    # binascii's CRC-CCITT started at 0xFFFF is an independent implementation of the same CRC.
    assert binascii.crc_hqx(data, 0xFFFF) == int(crc_hex, 16)


@pytest.mark.parametrize("raw_hex, encoded_hex", read_vectors("cobs.hex"))
def test_cobs_vectors(raw_hex, encoded_hex):
    raw, encoded = unhex(raw_hex), unhex(encoded_hex)
    assert cobs_encode(raw) == encoded
    assert cobs_decode(encoded) == raw
    assert 0 not in encoded


def test_cobs_decoder_accepts_trailing_code_after_full_run():
    raw = bytes(range(1, 255))
    assert cobs_decode(b"\xff" + raw + b"\x01") == raw


@pytest.mark.parametrize("payload_hex, wire_hex", read_vectors("frames.hex"))
def test_frame_vectors(payload_hex, wire_hex):
    payload, wire = unhex(payload_hex), unhex(wire_hex)
    assert encode_frame(payload) == wire
    assert wire.endswith(b"\x00") and wire.count(0) == 1
    assert decode_frame(wire[:-1]) == payload
    assert FrameDecoder().feed(wire) == [payload]


@pytest.mark.parametrize("wire_hex, error", read_vectors("bad_frames.hex"))
def test_bad_frame_vectors(wire_hex, error):
    wire = unhex(wire_hex)
    with pytest.raises(ERRORS[error]):
        decode_frame(wire[:-1])
    results = FrameDecoder().feed(wire)
    assert len(results) == 1 and isinstance(results[0], ERRORS[error])


def test_round_trip_random_payloads():
    rng = random.Random(20261214)
    decoder = FrameDecoder()
    for _ in range(300):
        length = rng.randint(0, MAX_PAYLOAD)
        # Zero-heavy and zero-free payloads exercise both COBS paths.
        payload = bytes(rng.choice((0, rng.randint(1, 255))) for _ in range(length))
        wire = encode_frame(payload)
        assert len(wire) - 1 <= MAX_ENCODED
        assert decoder.feed(wire) == [payload]
    assert decoder.pending == 0


def test_encode_rejects_oversized_payload():
    with pytest.raises(OversizeError, match="385 bytes"):
        encode_frame(bytes(MAX_PAYLOAD + 1))


def test_stream_split_at_every_byte():
    payloads = [b"", b"\x08\x01\x52\x00", bytes(range(256)), b"\x00" * 40]
    stream = b"".join(encode_frame(p) for p in payloads)
    for cut in range(len(stream) + 1):
        decoder = FrameDecoder()
        assert decoder.feed(stream[:cut]) + decoder.feed(stream[cut:]) == payloads
    decoder = FrameDecoder()
    byte_by_byte = [item for b in stream for item in decoder.feed(bytes((b,)))]
    assert byte_by_byte == payloads


def test_resync_after_garbage_and_errors_are_reported_in_order():
    good = encode_frame(b"\x08\x07")
    garbage = b"\x05\x41\x42\x00"  # COBS block that runs past its end
    corrupt = bytearray(encode_frame(b"\x08\x09"))
    corrupt[1] ^= 0x10
    results = FrameDecoder().feed(good + garbage + bytes(corrupt) + b"\x00\x00" + good)
    assert results[0] == b"\x08\x07"
    assert isinstance(results[1], CobsError)
    assert isinstance(results[2], CrcError)
    assert results[3] == b"\x08\x07"
    assert len(results) == 4  # the idle delimiters produce nothing


def test_oversized_stream_is_bounded_reported_once_and_recovers():
    decoder = FrameDecoder()
    assert decoder.feed(b"\x01" * 10_000) == []
    assert decoder.pending == 10_000
    results = decoder.feed(b"\x00" + encode_frame(b"ok"))
    assert isinstance(results[0], OversizeError) and "10000" in str(results[0])
    assert results[1:] == [b"ok"]
    assert decoder.pending == 0


def test_every_error_is_a_framing_error_with_a_message():
    for bad in (b"\x05\x41\x00", b"\x01\x00", b"\x03\x11\x22\x00"):
        (result,) = FrameDecoder().feed(bad)
        assert isinstance(result, FramingError) and str(result)
