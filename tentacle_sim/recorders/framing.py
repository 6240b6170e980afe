"""Where the camera of a video stands: one fixed 3/4 view that fits the region the tentacle can reach.

World frame, z up. The camera is MuJoCo's free camera (look-at point, distance, azimuth about z,
elevation); `fit_view` places it so a set of points fills a window of the image, and
`View.project` says where a world point lands in the picture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from tentacle_sim.geometry.rotations import quat_to_matrix
from tentacle_sim.recorders.base import RecordingInfo
from tentacle_sim.recorders.style import tentacle_length

__all__ = ["View", "fit_view", "camera_axes", "reach_region", "tentacle_length", "AZIMUTH_DEG", "ELEVATION_DEG",
           "FOVY_DEG", "REACH_WIDTH", "FILL"]

AZIMUTH_DEG = 125.0
"""Camera azimuth [deg] about world z: looks along (cos, sin) of it, so world x runs to the right."""
ELEVATION_DEG = -22.0
"""Camera elevation [deg]; negative looks down."""
FOVY_DEG = 30.0
"""Vertical field of view [deg] (narrower than MuJoCo's 45: less perspective distortion)."""
REACH_WIDTH = 0.5
"""Half-width of the reach region across the rest axis, in tentacle lengths [-]."""
FILL = 0.8
"""Fraction of the window's half-height (and of the image's half-width) the reach region may fill [-]."""


@dataclass(frozen=True)
class View:
    """A free camera's placement (MuJoCo's ``mjvCamera`` of type free).

    Attributes:
        lookat: Point looked at, world frame [m], shape (3,).
        distance: From the camera to `lookat` [m].
        azimuth: [deg] about world z.
        elevation: [deg]; negative looks down.
    """

    lookat: np.ndarray
    distance: float
    azimuth: float
    elevation: float

    def project(self, points: np.ndarray, width: int, height: int,
                fovy_deg: float = FOVY_DEG) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where world `points` [m], shape (n, 3), fall in a `width` x `height` image [pixels].

        Returns:
            (columns, rows, depths): pixel coordinates from the image's top-left corner (the
            centre of pixel (0, 0) at 0.5, 0.5) and the distances in front of the camera [m].
        """
        forward, right, up = camera_axes(self.azimuth, self.elevation)
        rel = np.asarray(points, dtype=float).reshape(-1, 3) - (self.lookat - self.distance * forward)
        depth = rel @ forward
        focal = height / (2 * math.tan(math.radians(fovy_deg) / 2))  # [pixels]
        with np.errstate(divide="ignore", invalid="ignore"):
            cols = 0.5 * width + focal * (rel @ right) / depth
            rows = 0.5 * height - focal * (rel @ up) / depth
        return cols, rows, depth

    def camera(self) -> mujoco.MjvCamera:
        """This placement as a free `mujoco.MjvCamera`."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation
        return cam


def camera_axes(azimuth_deg: float, elevation_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) unit vectors of a free camera, world frame (MuJoCo's convention)."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    return forward, np.cross(forward, up), up


def fit_view(points: np.ndarray, aspect: float, *, azimuth: float = AZIMUTH_DEG, elevation: float = ELEVATION_DEG,
             fovy_deg: float = FOVY_DEG, fill: float = FILL, top: float = 0.0, bottom: float = 0.0) -> View:
    """The nearest camera at `azimuth`, `elevation` that sees every point inside a window of the image.

    The window is the image less a band of `top` and of `bottom` (fractions of its height, for
    a caption and a legend), shrunk to `fill`. The camera backs off until each point projects
    inside the window's half-height and half-width about its centre, then moves its look-at
    point so the window's centre falls on the points' bounding-box centre.

    Args:
        points: World points to keep in view [m], shape (n, 3).
        aspect: Image width over height [-].
        azimuth: [deg].
        elevation: [deg].
        fovy_deg: Vertical field of view [deg].
        fill: Fraction of the window's half-axes the points may reach [-], in (0, 1].
        top: Height fraction kept clear at the top [-].
        bottom: Height fraction kept clear at the bottom [-].
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    forward, right, up = camera_axes(azimuth, elevation)
    rel = points - centre
    depth, x, y = rel @ forward, rel @ right, rel @ up
    tan_half = math.tan(math.radians(fovy_deg) / 2)
    tan_y = fill * (1.0 - top - bottom) * tan_half
    tan_x = fill * aspect * tan_half
    # a point at depth d + depth from the camera projects inside when |y| <= (d + depth) tan_y
    need = np.maximum(np.abs(y) / tan_y, np.abs(x) / tan_x) - depth
    size = float(np.max(np.linalg.norm(rel, axis=1))) or 1e-3
    distance = max(float(np.max(need)), float(np.max(depth)) + 0.1 * size, 1e-3)
    # the window's centre sits (bottom - top) of the half-height above the image centre
    shift = (bottom - top) * distance * tan_half
    return View(centre - shift * up, distance, azimuth, elevation)


def reach_region(info: RecordingInfo, anchor: np.ndarray) -> np.ndarray:
    """Points the camera keeps in view [m], shape (n, 3): a box along the rest axis, the path, `anchor`.

    The box runs from the base out by the tentacle's length along the base's z axis and
    `REACH_WIDTH` lengths to either side (a tentacle bent by up to about 90 degrees stays inside).
    """
    length = tentacle_length(info)
    rot = quat_to_matrix(info.base_quaternion)
    base = np.asarray(info.base_position, dtype=float)
    w = REACH_WIDTH * length
    corners = [base + s * rot[:, 2] + u * rot[:, 0] + v * rot[:, 1]
               for s in (0.0, length) for u in (-w, w) for v in (-w, w)]
    extra = [np.asarray(anchor, dtype=float).reshape(1, 3)]
    if info.desired_path is not None and len(info.desired_path):
        extra.append(np.asarray(info.desired_path, dtype=float).reshape(-1, 3))
    return np.concatenate([np.array(corners)] + extra)
