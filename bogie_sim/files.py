"""Atomic file output: a result is either complete on disk or absent, never half-written."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

__all__ = ["OutputError", "output_file", "output_dir", "write_bytes_atomic", "write_text_atomic",
           "write_json_atomic", "write_png_atomic", "png_bytes", "EncodedImages", "to_jsonable"]


class OutputError(ValueError):
    """An output path the user gave cannot hold what we write; one line naming it and why."""


def _kind(path: Path) -> str:
    """What a non-regular, existing path is, in words."""
    if path.is_dir():
        return "a directory"
    if path.is_char_device() or path.is_block_device():
        return "a device"
    if path.is_fifo():
        return "a named pipe"
    if path.is_socket():
        return "a socket"
    return "not a regular file"


def _label(path: Path, what: str | None) -> str:
    return f"{what} {path}" if what else str(path)


def _make_folder(folder: Path, label: str) -> None:
    """``mkdir -p folder``, or one :class:`OutputError` line naming the part that is in the way."""
    for part in [folder, *folder.parents]:
        if part.exists():
            if not part.is_dir():
                raise OutputError(f"{label}: {part} is a file, so it cannot hold a folder; expected a path "
                                  f"whose folders are folders")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"{label}: cannot create folder {folder} ({err.strerror or err})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{label}: folder {folder} is not writable")


def output_file(path: str | Path, what: str | None = None) -> Path:
    """The regular file that writing ``path`` will replace, its folder created; refuse anything else.

    A symbolic link is written through: its target is the file replaced, and
    the link stays a link. A directory, a device (``/dev/full``), a pipe or a
    socket at ``path`` is refused, as is a path under a regular file.

    Parameters
    ----------
    what : str, optional
        The option that gave the path (``"--out"``), for the message.

    Raises
    ------
    OutputError
        One line: ``"[what ]<path>: is <kind>; expected a path for a regular file"``.
    """
    path = Path(path)
    label = _label(path, what)
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    if target.exists() and not target.is_file():
        via = f"links to {target}, which " if target != path else ""
        raise OutputError(f"{label}: {via}is {_kind(target)}; expected a path for a regular file")
    _make_folder(target.parent, label)
    return target


def output_dir(path: str | Path, what: str | None = None) -> Path:
    """``path`` as an output folder, created when missing; a file or a path under a file is refused."""
    path = Path(path)
    label = _label(path, what)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{label}: is {'a file' if path.is_file() else _kind(path)}; expected a folder")
    _make_folder(path, label)
    return path


def _new_file_mode(existing: Path) -> int:
    """The mode a plain ``open(path, "w")`` would leave: the old file's, else 0o666 less the umask."""
    try:
        return existing.stat().st_mode & 0o7777
    except OSError:
        pass
    return 0o666 & ~_umask()


def _umask() -> int:
    try:  # Linux says it without changing it (os.umask would, for every thread, for a moment)
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


def write_bytes_atomic(path: str | Path, payload: bytes) -> Path:
    """Write ``payload`` to ``path`` through a temporary file in the same folder, then rename.

    ``os.replace`` is atomic on POSIX, so a reader (or a resumed sweep) never
    sees a partial file even if the process is killed mid-write. The file gets
    the mode ``open()`` would give it (``mkstemp`` alone makes it 0600); a
    link is written through (see :func:`output_file`); a directory or a
    special file at ``path`` raises :class:`OutputError` and is left alone.
    Returns ``path`` as given.
    """
    path = Path(path)
    target = output_file(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fchmod(handle.fileno(), _new_file_mode(target))
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_bytes_atomic(path, text.encode("utf-8"))


def to_jsonable(value):
    """Convert numpy scalars/arrays (and nested containers of them) to plain JSON types."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None  # JSON has no NaN/inf; null reads as "not measured"
    return value


def write_json_atomic(path: str | Path, data, indent: int | None = 2) -> Path:
    return write_text_atomic(path, json.dumps(to_jsonable(data), indent=indent))


def png_bytes(image: np.ndarray, path: str | Path = "image") -> bytes:
    """An RGB (H, W, 3) or single-channel uint8/uint16 image as PNG bytes (``path`` names it in an error)."""
    array = np.asarray(image)
    if array.ndim == 3:
        array = cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    ok, encoded = cv2.imencode(".png", array)
    if not ok:
        raise RuntimeError(f"{path}: PNG encoding failed for an array of shape {array.shape}, dtype {array.dtype}")
    return encoded.tobytes()


def write_png_atomic(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB (H, W, 3) or single-channel uint8/uint16 image as PNG, atomically."""
    return write_bytes_atomic(path, png_bytes(image, path))


class EncodedImages:
    """PNG files written from images, each distinct image encoded once (:meth:`write`).

    The methods of one scene write the same input (and often the same grey
    image) among their stage images: a 1280x960 RGB frame costs about 0.1 s
    to encode, its digest a few milliseconds. Keyed by the pixels' digest,
    shape and type, so equal images give the bytes :func:`write_png_atomic`
    writes; kept as long as the object (one scene's images).
    """

    def __init__(self) -> None:
        self._encoded: dict = {}

    def write(self, path: str | Path, image: np.ndarray) -> Path:
        """Write ``image`` to ``path`` as PNG, atomically; an image met before is not encoded again."""
        import hashlib

        array = np.ascontiguousarray(image)
        key = (array.shape, array.dtype.str, hashlib.sha256(array.reshape(-1).view(np.uint8)).digest())
        if key not in self._encoded:
            self._encoded[key] = png_bytes(array, path)
        return write_bytes_atomic(path, self._encoded[key])
