"""Packet framing for the real-time links: COBS around a header, a payload and a CRC-16 (docs/real-time.md).

Frame on the wire::

    COBS( kind:u8 | seq:u32 LE | length:u16 LE | payload[length] | crc:u16 BE ) 0x00

The CRC is CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR; check
value 0x29B1 for b"123456789") over kind..payload, computed with :func:`binascii.crc_hqx` from the standard
library. The explicit length makes any truncation a certain rejection; the CRC detects every 1-, 2- and 3-bit
error and every burst up to 16 bits in the frames used here (< 4 kB).
"""

import binascii
import struct
from dataclasses import dataclass

from cobs import cobs

from maglab.errors import MaglabError

HEADER = struct.Struct("<BIH")
CRC = struct.Struct(">H")
MAX_PAYLOAD_BYTES = 4096
DELIMITER = b"\x00"
SEQ_MODULUS = 1 << 32


class FrameError(MaglabError):
    """A frame failed its COBS decoding, length or CRC check."""


def crc16_ccitt_false(data):
    """CRC-16/CCITT-FALSE of ``data`` (bytes): poly 0x1021, init 0xFFFF, not reflected, no final XOR."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """A decoded frame: its kind (0-255), sequence number (0 to 2**32 - 1) and payload bytes."""

    kind: int
    seq: int
    payload: bytes


def encode_frame(kind, seq, payload):
    """The wire bytes (COBS-encoded, 0x00-terminated) of one frame.

    Parameters
    ----------
    kind : int
        Frame type, 0-255.
    seq : int
        Sequence number; taken modulo 2**32.
    payload : bytes
        At most MAX_PAYLOAD_BYTES bytes.

    Returns
    -------
    bytes
    """
    if not 0 <= kind <= 255:
        raise FrameError(f"The 'kind' parameter of a frame must be an integer in [0, 255]. Got {kind!r} instead.")
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise FrameError(f"The 'payload' of a frame must hold at most {MAX_PAYLOAD_BYTES} bytes. "
                         f"Got {len(payload)} instead.")
    body = HEADER.pack(kind, seq % SEQ_MODULUS, len(payload)) + bytes(payload)
    return cobs.encode(body + CRC.pack(crc16_ccitt_false(body))) + DELIMITER


def decode_frame(data):
    """The :class:`Frame` in ``data`` (one frame's bytes, with or without its trailing 0x00).

    Raises
    ------
    FrameError
        On a COBS error, a wrong length or a CRC mismatch.
    """
    if data.endswith(DELIMITER):
        data = data[:-1]
    if not data or DELIMITER in data:
        raise FrameError("A frame must be one non-empty COBS block without 0x00 bytes.")
    try:
        raw = cobs.decode(data)
    except cobs.DecodeError as error:
        raise FrameError(f"COBS decoding failed: {error}.") from None
    if len(raw) < HEADER.size + CRC.size:
        raise FrameError(f"A frame needs at least {HEADER.size + CRC.size} bytes. Got {len(raw)}.")
    kind, seq, length = HEADER.unpack_from(raw)
    if len(raw) != HEADER.size + length + CRC.size:
        raise FrameError(f"A frame announcing {length} payload bytes has {len(raw) - HEADER.size - CRC.size}.")
    body = raw[:-CRC.size]
    (crc,) = CRC.unpack_from(raw, len(body))
    if crc != crc16_ccitt_false(body):
        raise FrameError("CRC-16 mismatch.")
    return Frame(kind, seq, bytes(raw[HEADER.size:HEADER.size + length]))


class FrameDecoder:
    """Splits a byte stream at the 0x00 delimiters and decodes each frame; bad frames are counted, not raised."""

    def __init__(self, max_buffer_bytes=2 * MAX_PAYLOAD_BYTES + 64):
        self._buffer = bytearray()
        self._max = max_buffer_bytes
        self.rejected = 0

    def feed(self, data):
        """Frames completed by ``data`` (bytes), in order. An over-long unterminated run is dropped (counted)."""
        self._buffer += data
        frames = []
        while True:
            end = self._buffer.find(0)
            if end < 0:
                break
            chunk = bytes(self._buffer[:end])
            del self._buffer[:end + 1]
            if not chunk:
                continue
            try:
                frames.append(decode_frame(chunk))
            except FrameError:
                self.rejected += 1
        if len(self._buffer) > self._max:
            self._buffer.clear()
            self.rejected += 1
        return frames


def wrapped_difference(a, b):
    """a - b for two counters that wrap at SEQ_MODULUS (2**32), taken as the nearest (signed) difference."""
    delta = (a - b) % SEQ_MODULUS
    return delta - SEQ_MODULUS if delta >= SEQ_MODULUS // 2 else delta


def sequence_gap(previous, current):
    """How many frames were skipped between sequence numbers ``previous`` and ``current`` (mod 2**32):
    0 for the next one, negative for an old or duplicated frame (as a signed 32-bit difference minus one)."""
    return wrapped_difference(current, previous) - 1
