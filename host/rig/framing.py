"""Rig link framing: frame = COBS(payload || crc16_le) followed by one 0x00 delimiter.

The CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0) over the
payload bytes, appended low byte first. Payloads are at most MAX_PAYLOAD bytes (proto/README.md).
The same rules are implemented in the firmware core; tests/rig/vectors/ holds the vectors both
sides are checked against.
"""

from __future__ import annotations

from host.firmware_constants import CRC_SIZE, MAX_PAYLOAD
from host.firmware_constants import MAX_DECODED_FRAME as MAX_DECODED
from host.firmware_constants import MAX_ENCODED_FRAME as MAX_ENCODED  # COBS: a byte per started 254

DELIMITER = 0x00


class FramingError(ValueError):
    """A received frame that cannot be turned into a payload."""


class CobsError(FramingError):
    """The bytes between two delimiters are not valid COBS."""


class CrcError(FramingError):
    """The frame decoded but its CRC does not match its payload."""


class OversizeError(FramingError):
    """The frame is longer than the largest frame the protocol allows."""


class ShortFrameError(FramingError):
    """The frame decoded to fewer bytes than the CRC alone needs."""


def _crc16_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC16_TABLE = _crc16_table()


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of data; the check value over b"123456789" is 0x29B1."""
    crc = 0xFFFF
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC16_TABLE[(crc >> 8) ^ byte]
    return crc


def cobs_encode(data: bytes) -> bytes:
    """COBS-encode data (no delimiter). A final full run of 254 bytes gets no extra code byte."""
    out = bytearray()
    code_index = 0
    out.append(0)  # placeholder for the first code byte
    code = 1
    for position, byte in enumerate(data):
        if byte != 0:
            out.append(byte)
            code += 1
        if byte == 0 or code == 0xFF:
            out[code_index] = code
            code = 1
            if byte == 0 or position + 1 < len(data):
                code_index = len(out)
                out.append(0)
            else:
                return bytes(out)
    out[code_index] = code
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Decode one COBS block (without its delimiter); raises CobsError when malformed."""
    out = bytearray()
    index = 0
    length = len(data)
    while index < length:
        code = data[index]
        if code == 0:
            raise CobsError(f"zero byte at offset {index} inside a COBS frame")
        end = index + code
        if end > length:
            raise CobsError(
                f"COBS code 0x{code:02X} at offset {index} runs past the end of the "
                f"{length}-byte frame"
            )
        block = data[index + 1 : end]
        if DELIMITER in block:
            raise CobsError(f"zero byte inside the COBS block starting at offset {index}")
        out += block
        index = end
        if code != 0xFF and index < length:
            out.append(0)
    return bytes(out)


def encode_frame(payload: bytes) -> bytes:
    """Wire bytes for one payload, delimiter included."""
    if len(payload) > MAX_PAYLOAD:
        raise OversizeError(
            f"payload of {len(payload)} bytes exceeds the protocol maximum of {MAX_PAYLOAD}"
        )
    crc = crc16_ccitt_false(payload)
    return cobs_encode(bytes(payload) + bytes((crc & 0xFF, crc >> 8))) + bytes((DELIMITER,))


def decode_frame(encoded: bytes) -> bytes:
    """Payload of one frame given without its delimiter; raises a FramingError subclass."""
    if len(encoded) > MAX_ENCODED:
        raise OversizeError(
            f"frame of {len(encoded)} encoded bytes exceeds the maximum of {MAX_ENCODED}"
        )
    decoded = cobs_decode(encoded)
    if len(decoded) > MAX_DECODED:
        raise OversizeError(
            f"frame decodes to {len(decoded)} bytes, more than the maximum of {MAX_DECODED}"
        )
    if len(decoded) < CRC_SIZE:
        raise ShortFrameError(
            f"frame decodes to {len(decoded)} byte(s), fewer than the {CRC_SIZE}-byte CRC"
        )
    payload, crc_bytes = decoded[:-CRC_SIZE], decoded[-CRC_SIZE:]
    received = crc_bytes[0] | (crc_bytes[1] << 8)
    computed = crc16_ccitt_false(payload)
    if received != computed:
        raise CrcError(
            f"CRC mismatch: frame carries 0x{received:04X}, payload gives 0x{computed:04X}"
        )
    return payload


class FrameDecoder:
    """Streaming decoder: feed received bytes, get back complete payloads and errors in order.

    Each item returned by feed() is either the payload (bytes) of a good frame or a
    FramingError instance for a bad one; nothing is dropped silently. The buffer is bounded
    by MAX_ENCODED: a longer frame is discarded up to the next delimiter and reported once as
    OversizeError. Empty frames (two delimiters in a row) are idle fill and are skipped.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._overflowed = 0  # bytes seen in the current oversized frame; 0 when none

    def feed(self, data: bytes) -> list[bytes | FramingError]:
        results: list[bytes | FramingError] = []
        for byte in data:
            if byte == DELIMITER:
                results.extend(self._end_of_frame())
            elif self._overflowed:
                self._overflowed += 1
            elif len(self._buffer) == MAX_ENCODED:
                self._overflowed = len(self._buffer) + 1
                self._buffer.clear()
            else:
                self._buffer.append(byte)
        return results

    def _end_of_frame(self) -> list[bytes | FramingError]:
        if self._overflowed:
            length, self._overflowed = self._overflowed, 0
            return [
                OversizeError(
                    f"frame of at least {length} encoded bytes exceeds the maximum of "
                    f"{MAX_ENCODED}"
                )
            ]
        if not self._buffer:
            return []
        frame = bytes(self._buffer)
        self._buffer.clear()
        try:
            return [decode_frame(frame)]
        except FramingError as error:
            return [error]

    @property
    def pending(self) -> int:
        """Bytes of an unfinished frame currently held."""
        return len(self._buffer) + self._overflowed
