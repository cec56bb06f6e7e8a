"""Stage 3: Sobel edges and gradients, adaptive threshold to binary, dilation then erosion."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["sobel_magnitude", "gradient_magnitude", "pixel_gradient", "adaptive_binary", "dilate_erode", "odd_at_least"]


def odd_at_least(value: float, minimum: int = 3) -> int:
    """The nearest odd integer to ``value`` that is at least ``minimum``."""
    n = max(int(minimum), int(round(value)))
    return n if n % 2 == 1 else n + 1


def pixel_gradient(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 3x3 Sobel derivatives of a float image in grey levels per pixel: ``(d/dx, d/dy)``, float32.

    The Sobel kernels sum eight times the per-pixel difference; divided by
    eight, a unit ramp reads 1 and a sharp step of height ``A`` reads ``A / 2``
    (OpenCV's default border).
    """
    image = np.asarray(image, np.float32)
    return (cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=3) / 8.0, cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=3) / 8.0)


def gradient_magnitude(gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """``sqrt(gx^2 + gy^2)`` of two float32 derivative images, float32, the same bits on every call.

    Not ``cv2.magnitude``: OpenCV's IPP path rounds some pixels differently depending on how
    its output buffer happens to be aligned in memory, so one frame gave a seam's confidence a
    different last digit from one run to the next. Each operation here is correctly rounded
    (``np.hypot`` avoids overflow, which derivatives of 8-bit images cannot reach, at several
    times the cost).
    """
    magnitude = np.multiply(gx, gx, dtype=np.float32)
    magnitude += np.multiply(gy, gy, dtype=np.float32)
    return np.sqrt(magnitude, out=magnitude)


def sobel_magnitude(image: np.ndarray) -> np.ndarray:
    """Gradient magnitude by the 3x3 Sobel operator.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8

    Returns
    -------
    ndarray, shape (H, W), float32
        ``sqrt(gx^2 + gy^2)`` with the unnormalised Sobel kernels (a unit
        step gives 4), border ``BORDER_REFLECT`` like the median stage.
    """
    image = np.asarray(image)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ValueError(f"sobel_magnitude expects a 2-D uint8 image, got shape {image.shape} dtype {image.dtype}")
    gx = cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REFLECT)
    gy = cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REFLECT)
    return gradient_magnitude(gx, gy)


def adaptive_binary(magnitude: np.ndarray, block_size: int, offset: float, floor: float = 0.0) -> np.ndarray:
    """Adaptive threshold of an edge-magnitude image to a binary edge map.

    A pixel is an edge where its magnitude exceeds the mean magnitude of its
    ``block_size`` x ``block_size`` neighbourhood by more than ``offset``
    *and* is above ``floor``. The paper names an adaptive threshold without
    its form; the local-mean form (OpenCV ``ADAPTIVE_THRESH_MEAN_C``) keeps
    the ridge of a weak but long edge in a dim corner as well as a strong one
    under a lamp, and the floor stops flat regions from turning on their
    noise.

    Parameters
    ----------
    magnitude : ndarray, shape (H, W), float32 or uint8
        Edge magnitude, e.g. from :func:`sobel_magnitude`.
    block_size : int
        Odd side of the neighbourhood, pixels.
    offset : float
        How far above the local mean, in the units of ``magnitude``.
    floor : float
        Absolute lower bound, in the units of ``magnitude``.

    Returns
    -------
    ndarray, shape (H, W), uint8
        255 on edges, 0 elsewhere.
    """
    magnitude = np.asarray(magnitude, dtype=np.float32)
    if magnitude.ndim != 2:
        raise ValueError(f"adaptive_binary expects a 2-D magnitude image, got shape {magnitude.shape}")
    if block_size < 3 or block_size % 2 == 0:
        raise ValueError(f"block_size must be an odd integer >= 3, got {block_size!r}")
    local_mean = cv2.boxFilter(magnitude, cv2.CV_32F, (block_size, block_size), borderType=cv2.BORDER_REFLECT)
    binary = (magnitude > local_mean + offset) & (magnitude > floor)
    return binary.astype(np.uint8) * 255


def dilate_erode(binary: np.ndarray, size: int = 3) -> np.ndarray:
    """Dilation then erosion (a morphological closing) of a binary edge map.

    Bridges the one- or two-pixel breaks that texture leaves in a long edge
    so that the Hough accumulator sees it as one line.

    Parameters
    ----------
    binary : ndarray, shape (H, W), uint8
        0 / 255.
    size : int
        Side of the square structuring element; 1 returns a copy.

    Returns
    -------
    ndarray, shape (H, W), uint8
    """
    binary = np.asarray(binary, dtype=np.uint8)
    if size <= 1:
        return binary.copy()
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (int(size), int(size)))
    return cv2.erode(cv2.dilate(binary, kernel), kernel)
