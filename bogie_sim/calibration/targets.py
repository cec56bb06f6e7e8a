"""Printed calibration targets as textured plates in a scene, and their detection in an image.

A :class:`Board` is a ChArUco board (OpenCV's ``cv2.aruco.CharucoBoard``) or
a plain chessboard, printed on a thin plate. :func:`add_board` puts it into a
built scene as a mocap body (so it is moved between views without
recompiling) made of a textured quad, the print, on a slightly larger light
backing plate; both are visual only (``contype = conaffinity = 0``), like
every geom of the testbed that the robot need not touch. Its renders go
through :func:`bogie_sim.world.render.capture`, so lens distortion and the
sensor effects are those of every image.

Board frame (OpenCV's): the origin at the top-left corner of the print, x
along the columns, y along the rows (down the printed image), z into the
plate. ``cv2.aruco.CharucoBoard`` and :meth:`Board.object_points` use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import mujoco
import numpy as np

__all__ = ["Board", "BoardView", "add_board", "set_board_pose", "board_for_view", "BODY_NAME"]

BODY_NAME = "calibration_target"
# Texels per printed square: the print is sharper than any pixel of a view (a
# square covers at most ~100 px of the renders the targets are sized for).
TEXELS_PER_SQUARE = 128
# The backing plate: its border around the print and its thickness (metres).
BACKING_BORDER_M = 0.01
BACKING_THICKNESS_M = 0.003
# The backing's face lies this far behind the print, so the two never z-fight.
PRINT_OFFSET_M = 2e-4
# Paper white and plate grey, albedo in [0, 1].
BACKING_GREY = 0.8


@dataclass(frozen=True)
class BoardView:
    """The board's corners found in one image.

    Attributes
    ----------
    ids : ndarray, shape (N,), int
        Corner ids (ChArUco ids; chessboard: row-major index of the inner corner).
    image_points : ndarray, shape (N, 2), float32
        Sub-pixel corner positions, OpenCV pixel convention.
    object_points : ndarray, shape (N, 3), float32
        The same corners in the board frame, metres.
    """

    ids: np.ndarray
    image_points: np.ndarray
    object_points: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    def subset(self, keep: np.ndarray) -> "BoardView":
        """The corners where ``keep`` is true."""
        return BoardView(self.ids[keep], self.image_points[keep], self.object_points[keep])


@dataclass(frozen=True)
class Board:
    """A calibration board: its pattern and physical size.

    Parameters
    ----------
    kind : {"charuco", "chessboard"}
    columns, rows : int
        Squares along the board's x and y (at least 3 each).
    square_m : float
        Side of one square, metres.
    marker_ratio : float
        ChArUco marker side over square side.
    dictionary : int
        ``cv2.aruco`` predefined dictionary of the ChArUco markers.
    """

    kind: Literal["charuco", "chessboard"]
    columns: int
    rows: int
    square_m: float
    marker_ratio: float = 0.75
    dictionary: int = cv2.aruco.DICT_5X5_250

    def __post_init__(self):
        if self.kind not in ("charuco", "chessboard"):
            raise ValueError(f"board kind must be 'charuco' or 'chessboard', got {self.kind!r}")
        if self.columns < 3 or self.rows < 3:
            raise ValueError(f"a board needs at least 3 x 3 squares, got {self.columns} x {self.rows}")
        if not self.square_m > 0:
            raise ValueError(f"square_m must be positive, got {self.square_m}")

    @property
    def size_m(self) -> tuple[float, float]:
        """Width (x) and height (y) of the print."""
        return self.columns * self.square_m, self.rows * self.square_m

    @property
    def corner_count(self) -> int:
        """Inner corners: what a complete view detects."""
        return (self.columns - 1) * (self.rows - 1)

    def charuco(self) -> cv2.aruco.CharucoBoard:
        """OpenCV's board (metres)."""
        dictionary = cv2.aruco.getPredefinedDictionary(self.dictionary)
        return cv2.aruco.CharucoBoard((self.columns, self.rows), self.square_m, self.marker_ratio * self.square_m,
                                      dictionary)

    def object_points(self) -> np.ndarray:
        """Every inner corner in the board frame, shape (corner_count, 3), id order."""
        j, i = np.mgrid[1:self.rows, 1:self.columns]
        return np.column_stack([i.ravel() * self.square_m, j.ravel() * self.square_m,
                                np.zeros(i.size)]).astype(np.float32)

    def image(self) -> np.ndarray:
        """The print, grey uint8, ``TEXELS_PER_SQUARE`` per square; row 0 is the board's y = 0 edge."""
        width, height = self.columns * TEXELS_PER_SQUARE, self.rows * TEXELS_PER_SQUARE
        if self.kind == "charuco":
            return self.charuco().generateImage((width, height), marginSize=0, borderBits=1)
        j, i = np.mgrid[0:self.rows, 0:self.columns]
        squares = np.where((i + j) % 2 == 0, 0, 255).astype(np.uint8)
        return np.kron(squares, np.ones((TEXELS_PER_SQUARE, TEXELS_PER_SQUARE), np.uint8))

    def detect(self, rgb: np.ndarray) -> BoardView:
        """Find the board's corners in an RGB image (empty view when it is not there).

        ChArUco: ``cv2.aruco.CharucoDetector`` (markers, then the corners
        between them, refined to sub-pixel), so a partly hidden board still
        gives the corners it shows. Chessboard: ``cv2.findChessboardCornersSB``,
        which needs the whole board.
        """
        grey = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY) if rgb.ndim == 3 else rgb
        empty = BoardView(np.zeros(0, int), np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32))
        if self.kind == "charuco":
            corners, ids, _, _ = cv2.aruco.CharucoDetector(self.charuco()).detectBoard(grey)
            if ids is None or len(ids) == 0:
                return empty
            ids = ids.ravel().astype(int)
            return BoardView(ids, corners.reshape(-1, 2).astype(np.float32), self.object_points()[ids])
        found, corners = cv2.findChessboardCornersSB(grey, (self.columns - 1, self.rows - 1),
                                                     flags=cv2.CALIB_CB_ACCURACY)
        if not found:
            return empty
        ids = np.arange(self.corner_count)
        return BoardView(ids, corners.reshape(-1, 2).astype(np.float32), self.object_points())


def board_for_view(kind: str, view_width_m: float, fill: float = 0.6, columns: int = 9, rows: int = 7) -> Board:
    """A ``columns x rows`` board whose width is ``fill`` of a view ``view_width_m`` wide, square rounded to 0.5 mm."""
    square = max(round(fill * view_width_m / columns / 5e-4) * 5e-4, 1e-3)
    return Board(kind=kind, columns=columns, rows=rows, square_m=square)


def add_board(scene, board: Board) -> int:
    """Put ``board`` into a built scene as a mocap body and recompile it; returns the body's mocap index.

    The board's geoms are labelled background: they are no part of the
    workpiece or the robot. It starts far below the table, out of every view,
    until :func:`set_board_pose` places it.
    """
    spec = scene.spec
    if spec.body(BODY_NAME) is not None:
        raise ValueError(f"the scene already holds a calibration target ({BODY_NAME!r})")
    print_image = board.image()
    rgb = np.repeat(print_image[..., None], 3, axis=2)
    height, width = rgb.shape[:2]
    texture = spec.add_texture(name=f"{BODY_NAME}_print", type=mujoco.mjtTexture.mjTEXTURE_2D, width=width,
                               height=height, nchannel=3)
    texture.data = np.ascontiguousarray(rgb).tobytes()
    material = spec.add_material(name=f"{BODY_NAME}_print", rgba=[1, 1, 1, 1], specular=0.0, shininess=0.0,
                                 reflectance=0.0)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{BODY_NAME}_print"
    w, h = board.size_m
    mesh = spec.add_mesh(name=f"{BODY_NAME}_print")
    mesh.uservert = [0.0, 0.0, 0.0, w, 0.0, 0.0, w, h, 0.0, 0.0, h, 0.0]
    # Wound so that the face looks along the board's -z, out of the plate towards the camera.
    mesh.userface = [0, 2, 1, 0, 3, 2]
    # Row 0 of the texture data is v = 0 (tests/test_scene.py): texel rows follow the board's y.
    mesh.usertexcoord = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0]
    # A flat quad has no volume: its (unused) inertia is that of a shell.
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    body = spec.worldbody.add_body(name=BODY_NAME, mocap=True, pos=[0.0, 0.0, -10.0])
    body.add_geom(name=f"{BODY_NAME}_print", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{BODY_NAME}_print",
                  material=f"{BODY_NAME}_print", contype=0, conaffinity=0, group=2)
    border = BACKING_BORDER_M
    body.add_geom(name=f"{BODY_NAME}_backing", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[w / 2 + border, h / 2 + border, BACKING_THICKNESS_M / 2],
                  pos=[w / 2, h / 2, PRINT_OFFSET_M + BACKING_THICKNESS_M / 2],
                  rgba=[BACKING_GREY, BACKING_GREY, BACKING_GREY, 1.0], contype=0, conaffinity=0, group=2)
    scene.recompile()
    body_id = scene.model.body(BODY_NAME).id
    scene.geom_labels[scene.model.geom_bodyid == body_id] = 0  # LABELS["background"]
    return int(scene.model.body_mocapid[body_id])


def set_board_pose(data: mujoco.MjData, mocap: int, rotation: np.ndarray, origin_m: np.ndarray) -> None:
    """Place the board: ``rotation`` (board -> world, 3x3) and its origin corner in world metres."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rotation, dtype=np.float64).ravel())
    data.mocap_pos[mocap] = origin_m
    data.mocap_quat[mocap] = quat
