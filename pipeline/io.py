"""Reading images and JSON files, with one-line errors that name the file."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

__all__ = ["ImageReadError", "read_image", "write_image", "read_json"]


class ImageReadError(OSError):
    """An image file is missing or cannot be decoded; the message is one line naming it."""


def read_json(path: str | Path, what: str, error: type[Exception] = ValueError, missing: str | None = None):
    """Parsed JSON of ``path``; a missing or unreadable file raises ``error`` with one line naming it.

    Parameters
    ----------
    what : str
        What the file is, for the message ("camera file", "truth file", ...).
    error : exception type
        Raised with ``"<path>: no such <what>"`` or ``"<path>: not a readable JSON <what> (<why>)"``.
    missing : str, optional
        Message for a missing file instead of ``"no such <what>"`` (e.g. how to create it).
    """
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: {missing or f'no such {what}'}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise error(f"{path}: not a readable JSON {what} ({err})") from None


def read_image(path: str | Path) -> np.ndarray:
    """Read an image file as RGB.

    Parameters
    ----------
    path : str or Path
        PNG, JPEG, TIFF, BMP... anything OpenCV decodes. 16-bit images are
        scaled to 8 bits; grey images are replicated to 3 channels; alpha is
        dropped.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8

    Raises
    ------
    ImageReadError
        One line: ``"<path>: <what is wrong>"``.
    """
    path = Path(path)
    if not path.exists():
        raise ImageReadError(f"{path}: no such file")
    if path.is_dir():
        raise ImageReadError(f"{path}: is a directory, not an image file")
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError as err:
        raise ImageReadError(f"{path}: cannot read ({err.strerror or err})") from None
    if data.size == 0:
        raise ImageReadError(f"{path}: empty file")
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ImageReadError(f"{path}: not a readable image (OpenCV cannot decode it)")
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    elif image.dtype != np.uint8:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if image.ndim == 2:
        return np.repeat(image[:, :, None], 3, axis=2)
    if image.shape[2] == 4:
        image = image[:, :, :3]
    return np.ascontiguousarray(image[:, :, ::-1])


def write_image(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB (H, W, 3) or grey (H, W) uint8 image; the format follows the suffix."""
    image = np.asarray(image)
    if image.ndim == 3:
        image = image[:, :, ::-1]
    if not cv2.imwrite(str(path), np.ascontiguousarray(image)):
        raise OSError(f"{path}: could not write image (check the suffix and the folder)")
