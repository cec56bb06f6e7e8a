"""The pieces of a binary image labelled faster, and the chains walked from them, are the library's.

:func:`pipeline.stages.skeleton.label_pieces` labels with Grana's algorithm
instead of OpenCV's default (a third of the time on a 640x480 mask): the
labels, their raster order and the statistics must be the default's, since
the chains are taken in label order. :func:`skeleton_chains` walks each
piece's skeleton without labelling it again (thinning keeps a piece
connected): its chains must be what :func:`skeleton_paths` finds on the
whole skeleton.
"""

import cv2
import numpy as np
import pytest

from pipeline.stages.skeleton import label_pieces, skeleton_chains, skeleton_paths


def _texture_mask(seed: int, shape=(240, 320)) -> np.ndarray:
    """Thresholded smoothed noise (blobs and threads of every size) with two long lines through it."""
    rng = np.random.default_rng(seed)
    field = cv2.GaussianBlur(rng.normal(0.0, 1.0, shape), (0, 0), 1.5)
    mask = (field > 0.35).astype(np.uint8) * 255
    cv2.line(mask, (10, 30), (300, 200), 255, 2)
    cv2.ellipse(mask, (160, 120), (120, 80), 0, 200, 340, 255, 3)
    return mask


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_label_pieces_are_opencvs_default_labels_and_statistics(seed):
    mask = _texture_mask(seed)
    n, labels, stats = label_pieces(mask)
    n_ref, labels_ref, stats_ref, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    assert n == n_ref and n > 50  # a textured mask: many pieces
    np.testing.assert_array_equal(labels, labels_ref)
    np.testing.assert_array_equal(stats, stats_ref)


def test_label_pieces_takes_bool_and_uint8_alike():
    mask = _texture_mask(3)
    for a, b in zip(label_pieces(mask > 0), label_pieces(mask)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_skeleton_chains_are_skeleton_paths_of_its_skeleton(seed):
    mask = _texture_mask(seed)
    skel, chains = skeleton_chains(mask, min_extent_px=40.0, min_length_px=25.0, max_paths=6)
    assert len(chains) >= 2  # the two long lines at least
    # Piece by piece against the whole skeleton at once (labelled there): the same chains.
    expected = skeleton_paths(skel, min_length_px=25.0, max_paths=6)
    assert len(chains) == len(expected)
    for chain, ref in zip(chains, expected):
        np.testing.assert_array_equal(chain, ref)
