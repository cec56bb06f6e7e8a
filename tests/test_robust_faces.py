"""A plate's side face seen with the camera: its width is predicted, a gap's is not.

The scenes are ray cast through a tilted camera (no renderer): a plate 10 mm
thick on the table, its near side face towards the camera, and the same view
of a gap between two plates of that thickness.
"""

import numpy as np
import cv2
import pytest

import pipeline
from pipeline.camera import CameraModel
from pipeline.plane import SeamPlane
from pipeline.units import MM

WIDTH, HEIGHT = 640, 480
THICKNESS_MM = 10.0
TILT_DEG = 20.0  # from the vertical, looking away along world +y


def _camera(distance_mm: float = 320.0, focal_px: float = 800.0) -> CameraModel:
    """Looks at the world origin from ``distance_mm`` away, tilted ``TILT_DEG`` from straight down."""
    a = np.radians(TILT_DEG)
    centre = np.array([0.0, -np.sin(a), np.cos(a)]) * distance_mm * MM
    z = -centre / np.linalg.norm(centre)
    x = np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)  # image rows run towards the camera (world -y)
    R = np.vstack([x, y, z])
    K = np.array([[focal_px, 0.0, (WIDTH - 1) / 2.0], [0.0, focal_px, (HEIGHT - 1) / 2.0], [0.0, 0.0, 1.0]])
    return CameraModel(width=WIDTH, height=HEIGHT, K=K, dist=np.zeros(5), R=R, t=-R @ centre)


def _noisy(image: np.ndarray, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    image = cv2.GaussianBlur(image, (0, 0), 0.8) + rng.normal(0.0, 2.0, image.shape)
    return np.repeat(np.clip(image, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def _plane_y_mm(camera: CameraModel, z_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """World y (mm) where each pixel's ray meets the plane ``Z = z_mm`` and the table."""
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    uv = np.column_stack([u.ravel(), v.ravel()])
    top = camera.pixel_to_plane(uv, z_mm * MM)[:, 1].reshape(HEIGHT, WIDTH) / MM
    table = camera.pixel_to_plane(uv, 0.0)[:, 1].reshape(HEIGHT, WIDTH) / MM
    return top, table


def _cast(camera: CameraModel, gap_mm: float | None, seed: int = 3) -> np.ndarray:
    """The image of plates whose tops are at THICKNESS_MM; the far plate begins at world y = 0.

    ``gap_mm`` None: no near plate, the far plate's side face (y = 0, facing the camera) stands
    on the table; else a near plate ends ``gap_mm`` before it and the gap between is dark.
    """
    top, table = _plane_y_mm(camera, THICKNESS_MM)
    image = np.full((HEIGHT, WIDTH), 120.0)  # the table
    if gap_mm is None:
        image[table < 0.0] = 120.0
        image[(top < 0.0) & (table >= 0.0)] = 50.0  # the side face, from the plate's edge down to the table
        image[top >= 0.0] = 150.0
    else:
        image[top < -gap_mm] = 150.0  # the near plate
        image[(top >= -gap_mm) & (top < 0.0)] = 20.0  # the gap: a slot into the dark
        image[top >= 0.0] = 150.0
    return _noisy(image, seed)


def test_the_vertical_through_a_plane_point_is_found_at_the_height_that_reaches_a_pixel():
    camera = _camera()
    plane = SeamPlane(camera, THICKNESS_MM * MM)
    on_plane = np.array([[-40.0, 10.0, THICKNESS_MM], [30.0, -20.0, THICKNESS_MM], [5.0, 60.0, THICKNESS_MM]]) * MM
    a = camera.project(on_plane)
    for height_mm in (-THICKNESS_MM, 25.0):
        b = camera.project(on_plane + np.array([0.0, 0.0, height_mm * MM]))
        assert plane.vertical_reach_mm(a, b) == pytest.approx(height_mm, abs=1e-6)
    # Up in the image is away from the camera here: towards smaller rows.
    up = plane.up_px(a)
    assert np.allclose(np.linalg.norm(up, axis=1), 1.0) and (up[:, 1] < 0).all()


def test_a_plate_side_face_as_wide_as_predicted_is_not_a_seam_and_a_gap_is():
    camera = _camera()
    plane = SeamPlane(camera, THICKNESS_MM * MM)
    face = _cast(camera, gap_mm=None)
    # In pixels alone the face is a dark band with two sharp edges, like a gap ...
    assert pipeline.detect(face, method="robust").found
    # ... but with the camera it is as wide as a 10 mm face below the plate's edge: refused. It is
    # narrower than max_gap_width_mm on the plane (tan 20 deg x 10 mm = 3.6 mm), so the face's
    # width, not the width rule, is what refuses it.
    refused = pipeline.detect(face, method="robust", plane=plane)
    assert not refused.found, refused.seams[0].info.get("face_ratio")
    faces = [r for r in refused.diagnostics["rejected"] if "side face" in r["reason"]]
    assert faces and abs(faces[0]["face_ratio"] - 1.0) < 0.2, refused.reason
    assert faces[0]["width_median_mm"] < 4.5
    # A gap half as wide between two plates is not a face that tall: found on its centre line.
    gap_mm = 0.5 * THICKNESS_MM * np.tan(np.radians(TILT_DEG))
    found = pipeline.detect(_cast(camera, gap_mm=gap_mm), method="robust", plane=plane)
    assert found.found, found.reason
    y_mm = camera.pixel_to_plane(found.seams[0].points_px, THICKNESS_MM * MM)[:, 1] / MM
    # Within a pixel's footprint (0.4 mm) of the gap's centre.
    assert np.abs(np.median(y_mm) + 0.5 * gap_mm) < 0.4


def test_a_narrow_band_as_wide_as_a_thin_plate_face_is_ranked_below_a_gap():
    # A 3 mm plate's side face is 1.1 mm (2.7 px) across here: no wider than the blur makes any
    # thin line, so its width is not enough to refuse it; but matching the face's prediction it
    # is ranked below a gap that does not, although it is the darker and longer line. The gap,
    # 1.5 mm between two other plates 60 mm nearer the camera, is then the seam reported.
    thickness_mm, gap_mm = 3.0, 1.5
    camera = _camera()
    top, table = _plane_y_mm(camera, thickness_mm)
    image = np.full((HEIGHT, WIDTH), 120.0)  # the table
    image[table >= 0.0] = 10.0  # the far plate's side face, from y = 0 down to the table
    image[(top >= -60.0) & (top < -25.0)] = 140.0  # two plates nearer the camera ...
    image[top < -60.0 - gap_mm] = 140.0
    image[(top >= -60.0 - gap_mm) & (top < -60.0)] = 70.0  # ... and the gap between them
    image[top >= 0.0] = 150.0  # the far plate's top
    rgb = _noisy(image, seed=3)
    plane = SeamPlane(camera, thickness_mm * MM)

    def seam_y_mm(params):
        detection = pipeline.detect(rgb, method="robust", plane=plane, params=params)
        assert detection.found, detection.reason
        return float(np.median(camera.pixel_to_plane(detection.seams[0].points_px, thickness_mm * MM)[:, 1] / MM))

    # Judged by its darkness and length alone, the face's line wins ...
    assert abs(seam_y_mm({"face_width_tolerance": 0.0})) < 1.0
    # ... ranked by the face's width, the gap's centre line is reported (within a pixel, 0.4 mm).
    assert abs(seam_y_mm({}) - (-60.0 - 0.5 * gap_mm)) < 0.4


def test_a_wide_gap_measured_narrower_than_the_face_is_found_and_the_face_is_still_refused():
    # A close-up (160 mm away: 0.2 mm a pixel): a gap 85 % as wide as the face below its near edge
    # is ~15 px across, its width known to about a pixel, so 15 % is far outside the measurement's
    # own uncertainty (face_width_px / width, with the plate's thickness tolerance): a gap. The
    # plate's whole face at the same distance is within it and still refused.
    camera = _camera(distance_mm=160.0)
    plane = SeamPlane(camera, THICKNESS_MM * MM)
    gap_mm = 0.85 * THICKNESS_MM * np.tan(np.radians(TILT_DEG))
    gap = _cast(camera, gap_mm=gap_mm)
    found = pipeline.detect(gap, method="robust", plane=plane)
    assert found.found, found.reason
    info = found.seams[0].info
    assert abs(info["face_ratio"] - 0.85) < 0.05 and info["face_tolerance"] < 0.15
    y_mm = camera.pixel_to_plane(found.seams[0].points_px, THICKNESS_MM * MM)[:, 1] / MM
    assert np.abs(np.median(y_mm) + 0.5 * gap_mm) < 0.2  # a pixel's footprint
    # With the fixed 20 % tolerance (the width's own uncertainty ignored) it is refused as the face.
    fixed = pipeline.detect(gap, method="robust", plane=plane, params={"face_width_px": 100.0})
    assert not fixed.found
    assert any("side face" in r["reason"] for r in fixed.diagnostics["rejected"])
    face = pipeline.detect(_cast(camera, gap_mm=None), method="robust", plane=plane)
    assert not face.found
