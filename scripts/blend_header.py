"""Is this file a .blend that this Blender can read? Checked without Blender, in plain Python.

A .blend is a 12-byte header, ``BLENDER`` + pointer size (``_`` 4 bytes, ``-`` 8) + endianness
(``v`` little, ``V`` big) + the saving Blender's version in 3 digits (``304`` = 3.4), then blocks
(a block header: code, length, old address, SDNA index, count; then ``length`` bytes) up to the
block ``ENDB``. Blender 5.0 writes a 17-byte header, ``BLENDER17-01v0500`` (header size 17,
file format 1, little-endian, version 5.0), with 32-byte block headers (64-bit lengths). The
file may be compressed as a whole: zstd (Blender 3.0 and later) or gzip (before). The ``GLOB``
block holds the oldest Blender that reads the file without loss (``minversion``).

``check(path, version)`` walks the blocks to ``ENDB`` (seeking over their contents) and raises
BlendFileError with one line for a file that is not a .blend, is cut short, or needs a newer
Blender than ``version``. It reads zstd files with the ``zstandard`` module or the ``zstd``
program; with neither it checks only the zstd magic and lets Blender read the rest.
"""

from __future__ import annotations

import gzip
import os
import shutil
import struct
import subprocess
import zlib

ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
GZIP_MAGIC = b"\x1f\x8b"
CHUNK = 1 << 20


class BlendFileError(Exception):
    """A file Blender cannot read (or not without loss): ``str(e)`` is the one line."""


class _Stream:
    """read(n) and skip(n) over a decompressed stream (or a plain file, whose skips seek)."""

    def __init__(self, fh, seekable):
        self.fh, self.seekable = fh, seekable

    def read(self, n):
        return self.fh.read(n)

    def skip(self, n):
        """Skips n bytes; False when the stream ends first."""
        if self.seekable:
            here = self.fh.tell()
            return self.fh.seek(here + n) <= os.fstat(self.fh.fileno()).st_size
        while n > 0:
            got = len(self.fh.read(min(n, CHUNK)))
            if got == 0:
                return False
            n -= got
        return True


def _header(head):
    """(header length, block header struct, version digits, format 1?) from the first bytes."""
    if head[7:9] == b"17" and head[9:10] == b"-":  # Blender 5.0's header
        endian = {b"v": "<", b"V": ">"}.get(head[12:13])
        if head[10:12] != b"01" or endian is None or not head[13:17].isdigit():
            raise BlendFileError(f"unknown .blend header {head[:17]!r}")
        return 17, struct.Struct(endian + "4siQqq"), head[13:17].decode(), True
    pointer = {b"_": "I", b"-": "Q"}.get(head[7:8])
    endian = {b"v": "<", b"V": ">"}.get(head[8:9])
    if pointer is None or endian is None or not head[9:12].isdigit():
        raise BlendFileError(f"unknown .blend header {head[:12]!r}")
    return 12, struct.Struct(endian + "4si" + pointer + "ii"), head[9:12].decode(), False


def _version_text(digits):
    """'304' -> '3.4', '0500' -> '5.0'."""
    number = int(digits)
    return f"{number // 100}.{number % 100}"


def _walk(stream, header):
    """(the GLOB block's first bytes, whether DNA1 was met); BlendFileError when cut short."""
    size, bhead, _, new = header
    glob, dna, count = None, False, 0
    while True:
        raw = stream.read(bhead.size)
        if len(raw) < bhead.size:
            raise BlendFileError(f"truncated: it ends inside block {count + 1} (no ENDB block)")
        fields = bhead.unpack(raw)
        code, length = fields[0], fields[3] if new else fields[1]
        name = code.rstrip(b"\0").decode("ascii", "replace")
        if code == b"ENDB":
            return glob, dna
        if length < 0:
            raise BlendFileError(f"corrupt: block {count + 1} ({name}) has length {length}")
        if code == b"GLOB":
            body = stream.read(length)
            glob, ok = body, len(body) == length
        else:
            dna = dna or code == b"DNA1"
            ok = stream.skip(length)
        if not ok:
            raise BlendFileError(
                f"truncated: block {count + 1} ({name}) runs past the end of the file"
            )
        count += 1


def _min_version(glob, endian):
    """(minversion, minsubversion) stored in the GLOB block (FileGlobal: subvstr[4],
    subversion, minversion, minsubversion as shorts)."""
    if glob is None or len(glob) < 10:
        raise BlendFileError("corrupt: it has no GLOB block")
    return struct.unpack_from(endian + "hh", glob, 6)


def _open_zstd(path, fh):
    """A stream of the decompressed file, or None when no zstd decoder is available."""
    try:
        import zstandard
    except ImportError:
        zstandard = None
    if zstandard is not None:
        return zstandard.ZstdDecompressor().stream_reader(fh, read_across_frames=True), None
    program = shutil.which("zstd")
    if program is None:
        return None, None
    proc = subprocess.Popen(
        [program, "-dcq", "--", path], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL
    )
    return proc.stdout, proc


def _check_stream(stream, path_version, running):
    head = stream.read(17)
    if not head:
        raise BlendFileError("the file is empty")
    if len(head) < 12 and b"BLENDER".startswith(head[:7]):
        raise BlendFileError(f"truncated: {len(head)} bytes, shorter than a .blend header")
    if not head.startswith(b"BLENDER"):
        raise BlendFileError(f"not a .blend file (it starts with {head[:12]!r}, not BLENDER)")
    header = _header(head)
    extra = head[header[0] :]  # the 17 bytes read may run into the first block
    glob, _dna = _walk(_Prefixed(extra, stream), header)
    minimum = _min_version(glob, header[1].format[0])
    saved = _version_text(header[2])
    path_version.append(saved)
    if running is not None and tuple(minimum) > tuple(running):
        need = f"{minimum[0] // 100}.{minimum[0] % 100}"
        raise BlendFileError(
            f"saved by Blender {saved}, which needs Blender {need} or later to read it "
            f"(this is Blender {running[0] // 100}.{running[0] % 100})"
        )
    if not _dna:
        raise BlendFileError("corrupt: it has no DNA1 block (Blender's description of its data)")


class _Prefixed:
    """A stream with some bytes already read put back in front."""

    def __init__(self, prefix, stream):
        self.prefix, self.stream = prefix, stream

    def read(self, n):
        take, self.prefix = self.prefix[:n], self.prefix[n:]
        return take + (self.stream.read(n - len(take)) if n > len(take) else b"")

    def skip(self, n):
        take = min(n, len(self.prefix))
        self.prefix = self.prefix[take:]
        return self.stream.skip(n - take) if n > take else True


def check(path, running=None):
    """Raises BlendFileError (one line, without the path) unless ``path`` is a whole .blend
    that a Blender of file version ``running`` (``(major * 100 + minor, subversion)``, e.g.
    ``(304, 6)``; None: any) reads. Returns the saving Blender's version ("3.4"), or None
    for a zstd file that could not be decompressed here (Blender then judges it)."""
    found = []
    with open(path, "rb") as fh:
        magic = fh.read(4)
        fh.seek(0)
        try:
            if magic.startswith(GZIP_MAGIC):
                with gzip.GzipFile(fileobj=fh) as gz:
                    _check_stream(_Stream(gz, False), found, running)
            elif magic == ZSTD_MAGIC:
                return _check_zstd(path, fh, found, running)
            else:
                _check_stream(_Stream(fh, True), found, running)
        except EOFError:
            raise BlendFileError("truncated: the gzip data ends early") from None
        except (OSError, zlib.error):
            raise BlendFileError("corrupt gzip data") from None
    return found[0]


def _check_zstd(path, fh, found, running):
    reader, proc = _open_zstd(path, fh)
    if reader is None:
        return None
    try:
        _check_stream(_Stream(reader, False), found, running)
    except BlendFileError:
        raise
    except Exception:  # zstandard.ZstdError: not zstd data after all
        raise BlendFileError("corrupt zstd data") from None
    finally:
        if proc is not None:
            proc.stdout.close()
            proc.kill()
            proc.wait()
    return found[0]
