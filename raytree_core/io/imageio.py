"""Writing images: .npy (float32, linear) and .png (8-bit, sRGB-encoded), with the standard
library only. Files are written whole or not at all (see _atomic_write): a failed or killed write
never leaves a half-written image, nor, on Linux, a temporary file."""

from __future__ import annotations

import errno
import os
import secrets
import struct
import tempfile
import zlib

import numpy as np

FORMATS = (".png", ".npy")


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear values to sRGB-encoded values in [0, 1] (IEC 61966-2-1), clipped."""
    x = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def to_8bit(linear: np.ndarray) -> np.ndarray:
    return np.round(srgb_encode(linear) * 255).astype(np.uint8)


def png_bytes(rgb8: np.ndarray) -> bytes:
    """An 8-bit RGB (H, W, 3) or grey (H, W) array as PNG file bytes."""
    a = np.ascontiguousarray(rgb8, dtype=np.uint8)
    h, w = a.shape[:2]
    colour_type = 2 if a.ndim == 3 else 0
    raw = np.concatenate([np.zeros((h, 1), np.uint8), a.reshape(h, -1)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    header = struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )


def read_png(path) -> np.ndarray:
    """Reads back an 8-bit RGB or grey PNG written by png_bytes (filter type 0 only)."""
    data = open(path, "rb").read()
    pos, idat = 8, b""
    w = h = ctype = 0
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        tag = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + n]
        if tag == b"IHDR":
            w, h, _, ctype = struct.unpack(">IIBB", body[:10])
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    ch = 3 if ctype == 2 else 1
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * ch)
    if np.any(raw[:, 0]):
        raise ValueError(f"{path}: PNG filter types other than 0 are not supported")
    return raw[:, 1:].reshape((h, w, ch) if ch == 3 else (h, w))


def _atomic_write(path, write) -> None:
    """Writes a file so that it appears whole or not at all, and a kill leaves nothing behind.

    On Linux the data go into an unnamed file (O_TMPFILE) in the target's folder, which is
    given its name only once complete: a process killed while writing (SIGKILL included)
    leaves no file, as the kernel frees an unnamed file with its last descriptor. Elsewhere,
    or on a file system without O_TMPFILE, a hidden temporary file ``.raytree-XXXXXXXX`` is
    renamed; it is removed on any exception, KeyboardInterrupt included, but a SIGKILL (or a
    SIGTERM the program does not turn into an exception) leaves it behind.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not _write_unnamed(path, folder, write):
        _write_named(path, folder, write)


def _write_unnamed(path: str, folder: str, write) -> bool:
    """O_TMPFILE and a link through /proc/self/fd; False where that is not supported."""
    if not hasattr(os, "O_TMPFILE") or not os.path.isdir("/proc/self/fd"):
        return False
    try:
        # The mode goes through the umask as for open(): the permissions open() would give.
        fd = os.open(folder, os.O_TMPFILE | os.O_WRONLY, 0o666)
    except OSError as exc:
        # EOPNOTSUPP: the file system has no unnamed files; EISDIR: a kernel before 3.11.
        if exc.errno in (errno.EOPNOTSUPP, errno.EISDIR, errno.EINVAL):
            return False
        raise
    with os.fdopen(fd, "wb") as fh:
        write(fh)
        fh.flush()
        _link_into_place(f"/proc/self/fd/{fd}", path, folder)
    return True


def _link_into_place(unnamed: str, path: str, folder: str) -> None:
    dirfd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        name = os.path.basename(path)
        # A dir_fd makes os.link use linkat(AT_SYMLINK_FOLLOW), which links the file behind
        # the /proc symlink rather than the symlink itself.
        try:
            os.link(unnamed, name, dst_dir_fd=dirfd, follow_symlinks=True)
            return  # a new file: it gets its name in one step, no temporary name at all
        except FileExistsError:
            pass
        # Replacing a file: a hidden name, then a rename over the old one. Only a kill in the
        # microseconds between these two calls leaves the hidden name behind.
        while True:
            tmp = f".raytree-{secrets.token_hex(4)}"
            try:
                os.link(unnamed, tmp, dst_dir_fd=dirfd, follow_symlinks=True)
                break
            except FileExistsError:
                continue
        try:
            os.replace(tmp, name, src_dir_fd=dirfd, dst_dir_fd=dirfd)
        except BaseException:
            os.unlink(tmp, dir_fd=dirfd)
            raise
    finally:
        os.close(dirfd)


def _write_named(path: str, folder: str, write) -> None:
    """A hidden temporary file renamed when complete (where O_TMPFILE is missing)."""
    fd, tmp = tempfile.mkstemp(prefix=".raytree-", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        # mkstemp makes the file private (0600): give it the permissions open() would have.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_bytes(path, data: bytes) -> None:
    _atomic_write(path, lambda fh: fh.write(data))


def write_text(path, text: str) -> None:
    """UTF-8 text, through a temporary file and a rename: never a half-written file."""
    write_bytes(path, text.encode("utf-8"))


def write_array(path, array: np.ndarray) -> None:
    _atomic_write(path, lambda fh: np.save(fh, array))


def write_image(path, image: np.ndarray) -> None:
    """Writes a linear float image by the path's extension (.png or .npy)."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".npy":
        write_array(path, np.asarray(image, dtype=np.float32))
    elif ext == ".png":
        write_bytes(path, png_bytes(to_8bit(image)))
    else:
        raise ValueError(f"unknown image format '{ext}' (use {' or '.join(FORMATS)})")
