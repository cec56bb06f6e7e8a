"""Reading images and JSON files, with one-line errors that name the file."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from .ranks import values_at_ranks

__all__ = ["ImageReadError", "read_image", "image_notes", "to_uint8", "write_image", "read_json", "DARK_P99"]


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


#: An image whose 99th-percentile brightness is below this (of 255) is "very dark":
#: seams are hard to find in it, and a wrong bit depth is the usual cause.
DARK_P99 = 40


def read_image(path: str | Path, notes: list | None = None) -> np.ndarray:
    """Read an image file as RGB.

    Parameters
    ----------
    path : str or Path
        PNG, JPEG, TIFF, BMP... anything OpenCV decodes. Deeper images are
        scaled to 8 bits by :func:`to_uint8`; grey images are replicated to
        3 channels; alpha is dropped.
    notes : list, optional
        Gets one line per thing a user should know about how the file was
        read (:func:`image_notes`): the bit depth a deep image was read at
        (a 12-bit camera in a 16-bit PNG), and an image that is very dark.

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
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[:, :, :3]  # alpha is not light: it takes no part in the scaling either
    elif image.ndim == 3 and image.shape[2] == 2:
        image = image[:, :, 0]  # grey + alpha
    raw = image
    try:
        image = to_uint8(image)
    except ValueError as err:
        raise ImageReadError(f"{path}: {err}") from None
    if image.ndim == 2 or image.shape[2] == 1:
        rgb = cv2.cvtColor(np.ascontiguousarray(image.reshape(image.shape[:2])), cv2.COLOR_GRAY2RGB)
    else:
        rgb = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_BGR2RGB)  # a NumPy channel flip is ~10x slower
    if notes is not None:
        notes.extend(image_notes(raw, rgb))
    return rgb


def image_notes(raw: np.ndarray, rgb: np.ndarray) -> list[str]:
    """What a user should know about an image as read: its bit depth when deeper than 8, and if it is very dark.

    Parameters
    ----------
    raw : ndarray
        The decoded pixels before :func:`to_uint8`.
    rgb : ndarray, uint8
        The image the detector gets.
    """
    notes = []
    if np.issubdtype(raw.dtype, np.unsignedinteger) and raw.dtype != np.uint8:
        high = int(raw.max()) if raw.size else 0
        bits = max(8, high.bit_length())
        stored = raw.dtype.itemsize * 8
        if bits < stored:
            notes.append(f"{stored}-bit file whose values reach {high}: read as {bits}-bit data "
                         f"(scaled by 255/{2**bits - 1}, not by 255/{2**stored - 1})")
    elif raw.dtype != np.uint8:
        notes.append(f"{raw.dtype} pixels scaled to 8 bits (see pipeline.io.to_uint8 for the rule)")
    p99 = _percentile_99(rgb) if rgb.size else 0.0
    if p99 < DARK_P99:
        notes.append(f"very dark image: 99 % of the pixels are below {p99:.0f} of 255; the seam may not be found "
                     f"(check the exposure, or the bit depth the camera wrote)")
    return notes


def _percentile_99(rgb: np.ndarray) -> float:
    """``np.percentile(rgb.max(axis=2), 99)`` of a uint8 image, from the histogram of its brightest channel.

    The same value (the same linear interpolation between the two ranks), without a
    reduction over the channel axis and a partition of every pixel (~80 ms of a 1280x960 frame).
    """
    brightest = rgb[:, :, 0] if rgb.ndim == 3 else rgb
    for k in range(1, rgb.shape[2] if rgb.ndim == 3 else 1):
        brightest = np.maximum(brightest, rgb[:, :, k])
    position = 0.99 * (brightest.size - 1)
    low = int(np.floor(position))
    below, above = values_at_ranks(brightest, [low, min(low + 1, brightest.size - 1)])
    t = position - low
    # np.percentile's lerp: from the nearer end, for its rounding.
    return float(above - (above - below) * (1.0 - t) if t >= 0.5 else below + (above - below) * t)


def to_uint8(image: np.ndarray) -> np.ndarray:
    """Scale an image of any numeric dtype to uint8, keeping brightness linear.

    - uint8 is returned as is.
    - Unsigned integers keep their scale within the bit depth they use:
      the smallest ``b >= 8`` with ``max < 2**b`` (a 12-bit camera stored in
      16 bits, values up to 4095, is divided by 4095/255; a 16-bit file whose
      values stay below 256 is already 8-bit data). A plain ``>> 8`` would
      turn both into black.
    - Floats in [0, 1] are the usual normalised light: times 255. Other
      floats and signed integers are stretched from their minimum to their
      maximum.
    - Non-finite pixels (NaN, inf: a dead or saturated pixel in a float TIFF)
      take no part in the scaling and become 0, so one bad pixel does not
      make the whole image NaN or black.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, C)

    Returns
    -------
    ndarray, same shape, uint8

    Raises
    ------
    ValueError
        When no pixel is finite, or the dtype is not numeric.
    """
    image = np.asarray(image)
    if image.dtype == np.uint8:
        return image
    if image.dtype == np.bool_:
        return image.astype(np.uint8) * 255
    if not (np.issubdtype(image.dtype, np.integer) or np.issubdtype(image.dtype, np.floating)):
        raise ValueError(f"pixels of dtype {image.dtype} are not numbers")
    values = image.astype(np.float64)
    finite = np.isfinite(values)
    if not finite.any():
        raise ValueError("no pixel has a finite value")
    low, high = float(values[finite].min()), float(values[finite].max())
    if np.issubdtype(image.dtype, np.unsignedinteger):
        bits = max(8, int(high).bit_length())
        low, high = 0.0, float(2**bits - 1)
    elif np.issubdtype(image.dtype, np.floating) and low >= 0.0 and high <= 1.0:
        low, high = 0.0, 1.0
    elif np.issubdtype(image.dtype, np.signedinteger) and low >= 0 and high <= 255:
        low, high = 0.0, 255.0
    scale = 255.0 / (high - low) if high > low else 0.0
    scaled = np.where(finite, (values - low) * scale, 0.0)
    return np.clip(np.rint(scaled), 0, 255).astype(np.uint8)


def write_image(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB (H, W, 3) or grey (H, W) uint8 image; the format follows the suffix."""
    image = np.asarray(image)
    if image.ndim == 3:
        image = image[:, :, ::-1]
    if not cv2.imwrite(str(path), np.ascontiguousarray(image)):
        raise OSError(f"{path}: could not write image (check the suffix and the folder)")
