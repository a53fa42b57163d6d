"""The MCAP file layer under the reader, the repair scan and the fingerprints: a chunk record's
fixed layout, a cheap check of its length fields, and what a damaged file raises inside the
``mcap`` library and its decompressors (caught only around calls into them)."""

from __future__ import annotations

import io
import struct

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode

try:
    from zstandard import ZstdError as _ZstdError
except ImportError:  # without zstandard, mcap raises UnsupportedCompressionError (a McapError)

    class _ZstdError(Exception):  # type: ignore[no-redef]
        pass

MCAP_MAGIC = b"\x89MCAP0\r\n"
# What a damaged MCAP file raises inside the mcap library and its decompressors: a record that
# ends early (EndOfFile is a McapError; struct.error, EOFError), a bad chunk CRC (CRCValidationError
# is a ValueError), bytes that are no UTF-8 name (UnicodeDecodeError, a ValueError), a payload that
# does not decompress (zstandard.ZstdError; lz4.frame raises RuntimeError), an id or offset that
# leads nowhere (KeyError, IndexError). Caught only around calls into mcap, never around our code.
_MCAP_DAMAGE: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    EOFError,
    ValueError,
    _ZstdError,
    RuntimeError,
    KeyError,
    IndexError,
    OverflowError,  # a damaged length or offset too large for a seek or a read
)
# The same and the OS's errors around reading the file (one tuple: mypy rejects a starred one in except).
_MCAP_OR_OS_DAMAGE: tuple[type[BaseException], ...] = (*_MCAP_DAMAGE, OSError)

_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4  # start, end, uncompressed size, crc, compression length


def _stream_of(body: bytes) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(body))


def _chunk_record_end(data: bytes, pos: int) -> int | None:
    """End offset of a chunk record at ``pos`` whose length fields agree with each other and the
    file (a cheap test before the CRC), else None."""
    size = len(data)
    if pos + 9 + _CHUNK_FIXED > size or data[pos] != Opcode.CHUNK:
        return None
    (length,) = struct.unpack_from("<Q", data, pos + 1)
    end = pos + 9 + length
    if end > size or length < _CHUNK_FIXED + 8:
        return None
    (compression_length,) = struct.unpack_from("<I", data, pos + 9 + _CHUNK_FIXED - 4)
    if compression_length > 8 or pos + 9 + _CHUNK_FIXED + compression_length + 8 > end:
        return None
    start = pos + 9 + _CHUNK_FIXED
    if data[start : start + compression_length] not in (b"", b"zstd", b"lz4"):
        return None
    (records_length,) = struct.unpack_from("<Q", data, start + compression_length)
    if _CHUNK_FIXED + compression_length + 8 + records_length != length:
        return None
    return end
