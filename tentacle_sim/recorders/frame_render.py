"""Draw one recorded `Frame` as a picture: the tentacle, its magnets, arrows, and a caption.

Everything is drawn from the recording interface alone (`RecordingInfo` and `Frame`), the way
the MCAP and Rerun recorders draw it, into a small MuJoCo scene of its own (lights, a floor, a
sky), so a picture needs neither the physics nor its model. Drawn, world frame, z up:

- each body of the tentacle as a capsule from its frame origin along its local z, the clamp as a
  grey block, each magnet as a dark band round the tentacle where it sits (the magnet itself is
  inside), as long as the magnet;
- each magnet's moment as a red arrow of fixed length from its centre;
- the applied field as a blue arrow from a fixed anchor beside the base, length ∝ |B|;
- obstacles (translucent green) and the desired path (yellow), when the recording has them;
- a caption: the scenario's name, time [s], |B| [mT] and each magnet's twist [deg].

The camera stays fixed for the whole run, so that motion reads as motion: a 3/4 view from above
that fits the region the tentacle can reach (the rest axis, from the base out by the tentacle's
length, widened sideways by half a length) and the desired path (see `framing`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from tentacle_sim.geometry.rotations import quat_to_matrix
from tentacle_sim.recorders.base import Frame, RecordingInfo
from tentacle_sim.recorders.framing import FOVY_DEG, fit_view, reach_region, tentacle_length
from tentacle_sim.recorders.offscreen import OffscreenRenderer

__all__ = ["FrameRenderer", "caption_lines", "scene_xml",
           "TENTACLE_RGBA", "MOMENT_RGBA", "FIELD_RGBA"]

TENTACLE_RGBA = (0.85, 0.55, 0.35, 1.0)
MAGNET_RGBA = (0.35, 0.35, 0.4, 1.0)
MOMENT_RGBA = (0.9, 0.1, 0.1, 1.0)
FIELD_RGBA = (0.1, 0.4, 0.95, 1.0)
CLAMP_RGBA = (0.45, 0.45, 0.5, 1.0)
OBSTACLE_RGBA = (0.5, 0.8, 0.5, 0.35)
PATH_RGBA = (0.95, 0.75, 0.1, 1.0)

CAPTION_BAND = 0.12
"""Height fraction at the top of the image kept for the caption [-]."""
LEGEND_BAND = 0.06
"""Height fraction at the bottom kept for the arrows' legend [-]."""
MAX_PATH_SEGMENTS = 400
"""The desired path is drawn with at most this many segments."""
OBSTACLE_KINDS = ("box", "capsule", "plane")
XRAY_WEIGHT = 0.6
"""Opacity [-] of the moment arrows drawn over what hides them."""
XRAY_THRESHOLD = 8
"""Brightest channel above which a pixel of the arrows-only pass counts as an arrow [0-255]."""
_SKYBOX = mujoco.mjtRndFlag.mjRND_SKYBOX.value


def scene_xml(width: int, height: int, centre: np.ndarray, floor_z: float, length: float) -> str:
    """MJCF of the backdrop: offscreen buffer, lights, a checkered floor at `floor_z` [m], a sky.

    No shadows: in software OpenGL they double the cost of a frame. The floor's squares are half
    a tentacle length wide; `centre` [m] is the model's centre (its extent, a few tentacle
    lengths, sets MuJoCo's clipping planes).
    """
    half = 6.0 * length
    c = " ".join(f"{v:.9g}" for v in (centre[0], centre[1], floor_z))
    return f"""<mujoco>
  <statistic extent="{1.5 * length:.9g}" center="{" ".join(f"{v:.9g}" for v in centre)}"/>
  <visual>
    <global offwidth="{width}" offheight="{height}" fovy="{FOVY_DEG}"/>
    <quality offsamples="4" numslices="16" numstacks="8"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0.82 0.86 0.92"
             width="64" height="64"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.94 0.94 0.94" rgb2="0.88 0.88 0.9"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="{2 * half / length:g} {2 * half / length:g}"
              reflectance="0"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 1" dir="-0.3 0.2 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <geom name="floor" type="plane" pos="{c}" size="{half:.9g} {half:.9g} {length:.9g}"
          material="floor" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>"""


def caption_lines(info: RecordingInfo, frame: Frame) -> list[str]:
    """The caption's text: name, time [s] and |B| [mT]; then each magnet's twist [deg] if recorded."""
    lines = [f"{info.name}    t = {frame.time:6.3f} s    |B| = {1e3 * float(np.linalg.norm(frame.field)):5.2f} mT"]
    index = {n: i for i, n in enumerate(info.metric_names)}
    twists = []
    for m in info.magnets:
        i = index.get(f"{m.name}.twist_deg")
        if i is not None:
            value = float(frame.metrics[i])
            twists.append(f"{m.name} {value:+7.1f}\N{DEGREE SIGN}" if math.isfinite(value) else f"{m.name}    n/a")
    if twists:
        lines.append("twist:  " + "    ".join(twists))
    return lines


class FrameRenderer:
    """Renders frames of one recording into RGB images.

    Args:
        info: The recording's fixed part.
        width: Image width [pixels], even.
        height: Image height [pixels], even.
        moment_arrow_length: Drawn length of a moment arrow [m]; default a quarter of the
            tentacle's length (as in the MCAP and Rerun recordings).
        field_arrow_scale: Drawn length of the field arrow per tesla [m/T]; default half the
            tentacle's length per 20 mT.
        field_anchor: Tail of the field arrow, world frame [m], shape (3,); default beside the
            base, 0.4 tentacle lengths along world +x.

    Raises:
        NotAvailableError: No OpenGL backend works here.
        ValueError: A size is not an even number >= 16, a desired path is not (n, 3), or an
            obstacle's kind is unknown.
    """

    def __init__(self, info: RecordingInfo, width: int, height: int, *,
                 moment_arrow_length: float | None = None, field_arrow_scale: float | None = None,
                 field_anchor: np.ndarray | None = None):
        for name, value in (("width", width), ("height", height)):
            if int(value) != value or value < 16 or value % 2:
                raise ValueError(f"{name} must be an even number of pixels >= 16, found {value!r}")
        self.info = info
        self.width, self.height = int(width), int(height)
        length = tentacle_length(info)
        base = np.asarray(info.base_position, dtype=float)
        self._moment_len = moment_arrow_length or 0.25 * length
        self._field_scale = field_arrow_scale or 0.5 * length / 0.02
        self._anchor = (np.asarray(field_anchor, dtype=float) if field_anchor is not None
                        else base + np.array([0.4 * length, 0.0, 0.0]))
        self._radius = float(np.mean(info.body_radii)) if len(info.body_names) else 0.001
        self._shaft = 0.4 * self._radius  # arrow shaft radius [m]
        self._path = self._path_points(info)
        for ob in info.obstacles:  # refused at open, not at the first frame
            if ob.kind not in OBSTACLE_KINDS:
                raise ValueError(f"obstacle {ob.name!r}: kind must be one of {OBSTACLE_KINDS}, found {ob.kind!r}")
        region = reach_region(info, self._anchor)
        self.view = fit_view(region, self.width / self.height, top=CAPTION_BAND, bottom=LEGEND_BAND)
        model = mujoco.MjModel.from_xml_string(scene_xml(
            self.width, self.height, self.view.lookat, float(region[:, 2].min()) - 0.1 * length, length))
        self._renderer = OffscreenRenderer(model, self.width, self.height, max_geom=self._geom_count() + 16)
        self._camera = self.view.camera()
        self._font = None

    @property
    def backend(self) -> str:
        """The OpenGL backend in use (``"egl"``, ``"osmesa"`` or ``"glfw"``)."""
        return self._renderer.backend

    def render(self, frame: Frame) -> np.ndarray:
        """`frame` as an image with its caption, shape (height, width, 3), uint8."""
        scene = self._renderer.update_scene(self._camera)
        self._add_geoms(scene, frame)
        image = self._renderer.render()
        image = self._xray_moments(image, frame)
        return self._draw_caption(image, caption_lines(self.info, frame))

    def _xray_moments(self, image: np.ndarray, frame: Frame) -> np.ndarray:
        """`image` with the moment arrows shown through the tentacle at `XRAY_WEIGHT` opacity.

        A moment along the tentacle's axis lies inside it: a second pass draws the arrows alone
        on black (no floor, no sky), reads back only the rectangle they project into, and blends
        them in wherever they are.
        """
        scene = self._renderer.scene
        scene.ngeom = 0
        ends = self._add_moments(_GeomAdder(scene), frame)
        region = self._pixel_box(ends) if ends else None
        if region is None:
            return image
        flags = scene.flags
        saved, flags[_SKYBOX] = flags[_SKYBOX], 0
        try:
            arrows = self._renderer.render(region)
        finally:
            flags[_SKYBOX] = saved
        mask = np.maximum(np.maximum(arrows[..., 0], arrows[..., 1]), arrows[..., 2]) > XRAY_THRESHOLD
        left, top, width, height = region
        window = image[top:top + height, left:left + width]
        window[mask] = (window[mask] * (1.0 - XRAY_WEIGHT) + arrows[mask] * XRAY_WEIGHT).round().astype(np.uint8)
        return image

    def _pixel_box(self, points: list[np.ndarray]) -> tuple[int, int, int, int] | None:
        """(left, top, width, height) [pixels] holding the arrows through `points` [m]; the whole
        image when one lies behind the camera, None when the box falls outside the image."""
        cols, rows, depth = self.view.project(np.array(points), self.width, self.height)
        if np.any(depth <= 0) or not np.all(np.isfinite(cols) & np.isfinite(rows)):
            return 0, 0, self.width, self.height
        # room for the arrow heads: their radius, seen at the nearest depth, and antialiasing
        pad = 4 + 2.0 * self._shaft / float(np.min(depth)) * self.height / (2 * math.tan(math.radians(FOVY_DEG) / 2))
        left, right = max(0, math.floor(cols.min() - pad)), min(self.width, math.ceil(cols.max() + pad))
        top, bottom = max(0, math.floor(rows.min() - pad)), min(self.height, math.ceil(rows.max() + pad))
        if right <= left or bottom <= top:
            return None
        return left, top, right - left, bottom - top

    def close(self) -> None:
        """Free the GL context; safe to call twice."""
        self._renderer.close()

    # -- geoms -----------------------------------------------------------------------------------

    @staticmethod
    def _path_points(info: RecordingInfo) -> np.ndarray | None:
        if info.desired_path is None:
            return None
        path = np.asarray(info.desired_path, dtype=float)
        if path.ndim != 2 or path.shape[1] != 3:
            raise ValueError(f"desired_path must have shape (n, 3), found {path.shape}")
        step = max(1, math.ceil((len(path) - 1) / MAX_PATH_SEGMENTS))
        return np.concatenate([path[::step], path[-1:]]) if len(path) > 1 else path

    def _geom_count(self) -> int:
        info = self.info
        path = 0 if self._path is None else len(self._path) - 1
        return len(info.body_names) + 2 * len(info.magnets) + len(info.obstacles) + path + 2

    def _add_geoms(self, scene: mujoco.MjvScene, frame: Frame) -> None:
        info = self.info
        add = _GeomAdder(scene)
        base_rot = quat_to_matrix(info.base_quaternion)
        r0 = float(info.body_radii[0]) if len(info.body_names) else self._radius
        add.solid(mujoco.mjtGeom.mjGEOM_BOX, [1.6 * r0, 1.6 * r0, 0.5 * r0],
                  np.asarray(info.base_position, float) - 0.5 * r0 * base_rot[:, 2], base_rot, CLAMP_RGBA)
        for ob in info.obstacles:
            self._add_obstacle(add, ob)
        if self._path is not None:
            for a, b in zip(self._path[:-1], self._path[1:]):
                add.connector(mujoco.mjtGeom.mjGEOM_CAPSULE, 0.25 * self._radius, a, b, PATH_RGBA)
        rots = [quat_to_matrix(q) for q in frame.body_quaternions]
        for p, rot, r, h in zip(frame.body_positions, rots, info.body_radii, info.body_lengths):
            add.solid(mujoco.mjtGeom.mjGEOM_CAPSULE, [r, h / 2, 0.0], p + 0.5 * h * rot[:, 2], rot, TENTACLE_RGBA)
        for m, centre in zip(info.magnets, frame.magnet_positions):
            rot = rots[m.body_index] if m.body_index >= 0 else base_rot
            band = max(m.diameter / 2, self._radius_at(m)) * 1.06  # just outside the surface
            add.solid(mujoco.mjtGeom.mjGEOM_CYLINDER, [band, m.length / 2, 0.0], centre, rot, MAGNET_RGBA)
        self._add_moments(add, frame)
        tip = self._anchor + self._field_scale * np.asarray(frame.field, dtype=float)
        if np.all(np.isfinite(tip)) and np.linalg.norm(tip - self._anchor) > 1e-3 * self._moment_len:
            add.connector(mujoco.mjtGeom.mjGEOM_ARROW, self._shaft, self._anchor, tip, FIELD_RGBA)

    def _add_moments(self, add: _GeomAdder, frame: Frame) -> list[np.ndarray]:
        """Add the moment arrows; their tails and tips [m]."""
        ends = []
        for centre, moment in zip(frame.magnet_positions, frame.magnet_moments):
            norm = float(np.linalg.norm(moment))
            if norm > 0 and math.isfinite(norm) and np.all(np.isfinite(centre)):
                tip = centre + self._moment_len * np.asarray(moment) / norm
                add.connector(mujoco.mjtGeom.mjGEOM_ARROW, self._shaft, centre, tip, MOMENT_RGBA)
                ends += [np.asarray(centre, dtype=float), tip]
        return ends

    def _radius_at(self, magnet) -> float:
        """Section radius [m] of the body that carries `magnet` (the first body's for the clamp's)."""
        radii = self.info.body_radii
        return float(radii[max(magnet.body_index, 0)]) if len(radii) else self._radius

    @staticmethod
    def _add_obstacle(add: _GeomAdder, ob) -> None:
        rot = quat_to_matrix(ob.quaternion)
        size = np.asarray(ob.size, dtype=float)
        if ob.kind == "box":
            add.solid(mujoco.mjtGeom.mjGEOM_BOX, size, ob.position, rot, OBSTACLE_RGBA)
        elif ob.kind == "capsule":
            add.solid(mujoco.mjtGeom.mjGEOM_CAPSULE, [size[0], size[1], 0.0], ob.position, rot, OBSTACLE_RGBA)
        elif ob.kind == "plane":  # a thin slab: MuJoCo's plane is drawn infinite and one-sided
            thickness = 1e-3 * max(float(size[0]), float(size[1]))
            add.solid(mujoco.mjtGeom.mjGEOM_BOX, [size[0], size[1], thickness], ob.position, rot, OBSTACLE_RGBA)

    # -- caption ---------------------------------------------------------------------------------

    def _draw_caption(self, image: np.ndarray, lines: list[str]) -> np.ndarray:
        from PIL import Image, ImageDraw, ImageFont

        if self._font is None:
            try:
                self._font = ImageFont.load_default(size=max(10, round(self.height / 30)))
            except (TypeError, ImportError, OSError):  # Pillow < 10.1 or without FreeType: fixed size
                self._font = ImageFont.load_default()
        font = self._font
        picture = Image.fromarray(image)
        draw = ImageDraw.Draw(picture, "RGBA")
        pad = max(4, self.height // 80)
        line_h = getattr(font, "size", 11) + pad // 2
        draw.rectangle([0, 0, self.width, 2 * pad + line_h * len(lines)], fill=(255, 255, 255, 190))
        for k, text in enumerate(lines):
            draw.text((pad, pad + k * line_h), text, fill=(20, 20, 20), font=font)
        # legend of the arrows, bottom left
        y = self.height - pad - line_h
        x = pad
        for label, rgba in (("field B", FIELD_RGBA), ("magnet moment m", MOMENT_RGBA)):
            colour = tuple(round(255 * c) for c in rgba[:3])
            draw.rectangle([x, y + line_h // 2 - 2, x + 3 * pad, y + line_h // 2 + 2], fill=colour)
            x += 4 * pad
            draw.text((x, y), label, fill=(20, 20, 20), font=font)
            x += round(draw.textlength(label, font=font)) + 3 * pad
        return np.asarray(picture)


class _GeomAdder:
    """Appends geoms to an `mjvScene` after `mjv_updateScene`; refuses when the scene is full."""

    def __init__(self, scene: mujoco.MjvScene):
        self.scene = scene

    def _next(self):
        if self.scene.ngeom >= self.scene.maxgeom:
            raise RuntimeError(f"the scene holds at most {self.scene.maxgeom} geoms")
        geom = self.scene.geoms[self.scene.ngeom]
        self.scene.ngeom += 1
        return geom

    def solid(self, kind, size, pos, rot, rgba) -> None:
        mujoco.mjv_initGeom(self._next(), int(kind), np.asarray(size, dtype=float),
                            np.asarray(pos, dtype=float), np.asarray(rot, dtype=float).reshape(9),
                            np.asarray(rgba, dtype=np.float32))

    def connector(self, kind, width, start, end, rgba) -> None:
        geom = self._next()
        mujoco.mjv_initGeom(geom, int(kind), np.zeros(3), np.zeros(3), np.eye(3).reshape(9),
                            np.asarray(rgba, dtype=np.float32))
        mujoco.mjv_connector(geom, int(kind), float(width), np.asarray(start, dtype=float),
                             np.asarray(end, dtype=float))
