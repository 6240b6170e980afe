"""Draw one recorded `Frame` as a picture: the tentacle, its magnets, arrows, and a caption.

Everything is drawn from the recording interface alone (`RecordingInfo` and `Frame`), the way
the MCAP and Rerun recorders draw it, into a small MuJoCo scene of its own (lights, a floor, a
sky), so a picture needs neither the physics nor its model. Drawn, world frame, z up:

- each body of the tentacle as a capsule from its frame origin along its local z, the clamp as a
  grey block, each magnet as a grey band round the tentacle where it sits (the magnet itself is
  inside), as long as the magnet;
- each magnet's moment as a red arrow of fixed length from its centre;
- the applied field as a blue arrow from a fixed anchor beside the base, length ∝ |B|;
- each external magnet (``[[field.dipole]]``, a robot-held EPM) as a box along its moment, with the
  moment's arrow (in the picture when the camera's framing of the tentacle includes it);
- obstacles (translucent green) and the desired path (yellow), when the recording has them;
- a lumen's wall, translucent (a mesh geom of the scene's own model), and the frame's wall
  contacts that carry a force: a red ball at each and a magenta arrow along its normal that ends
  at it (the wall's push), length ∝ its normal force (at most `MAX_CONTACTS` contacts, the largest
  forces); the floor lies below the wall too;
- a caption: the scenario's name, time [s], |B| [mT] and each magnet's twist [deg].

Colours and sizes come from `style.STYLE`, shared with the MCAP and Rerun recorders.

The camera stays fixed for the whole run, so that motion reads as motion: a 3/4 view from above
that fits the region the tentacle can reach (the rest axis, from the base out by the tentacle's
length, widened sideways by half a length) and the desired path (see `framing`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from tentacle_sim.geometry.rotations import quat_to_matrix
from tentacle_sim.recorders.base import Frame, RecordingInfo, check_obstacles, desired_path, loaded_contacts
from tentacle_sim.recorders.framing import FOVY_DEG, fit_view, reach_region
from tentacle_sim.recorders.offscreen import MAX_IMAGE_SIDE, MIN_IMAGE_SIDE, OffscreenRenderer, valid_image_size
from tentacle_sim.recorders.style import PALETTE, STYLE, drawn_scales, rgba8

__all__ = ["FrameRenderer", "caption_lines", "scene_xml",
           "TENTACLE_RGBA", "MOMENT_RGBA", "FIELD_RGBA"]

TENTACLE_RGBA = STYLE.link.rgba
MOMENT_RGBA = STYLE.moment.rgba
FIELD_RGBA = STYLE.field.rgba
"""The colours of `style.STYLE` the legend names (kept here under their former names)."""

CAPTION_BAND = 0.12
"""Height fraction at the top of the image kept for the caption [-]."""
LEGEND_BAND = 0.06
"""Height fraction at the bottom kept for the arrows' legend [-]."""
MAX_PATH_SEGMENTS = 400
"""The desired path is drawn with at most this many segments."""
XRAY_WEIGHT = 0.6
"""Opacity [-] of the moment arrows drawn over what hides them."""
XRAY_THRESHOLD = 8
"""Brightest channel above which a pixel of the arrows-only pass counts as an arrow [0-255]."""
MAX_CONTACTS = 100
"""Wall contacts drawn per frame at most (those of the largest normal forces)."""
LUMEN_GEOM = "lumen"
"""Name of the lumen wall's mesh and geom in the scene's model."""
_SKYBOX = mujoco.mjtRndFlag.mjRND_SKYBOX.value


def scene_xml(width: int, height: int, centre: np.ndarray, floor_z: float, length: float) -> str:
    """MJCF of the backdrop: offscreen buffer, lights, a checkered floor at `floor_z` [m], a sky.

    No shadows: in software OpenGL they double the cost of a frame. The floor's squares are half
    a tentacle length wide; `centre` [m] is the model's centre (its extent, a few tentacle
    lengths, sets MuJoCo's clipping planes).
    """
    half = 6.0 * length
    c = " ".join(f"{v:.9g}" for v in (centre[0], centre[1], floor_z))

    def rgb(rgba):
        return " ".join(f"{v:g}" for v in rgba[:3])

    return f"""<mujoco>
  <statistic extent="{1.5 * length:.9g}" center="{" ".join(f"{v:.9g}" for v in centre)}"/>
  <visual>
    <global offwidth="{width}" offheight="{height}" fovy="{FOVY_DEG}"/>
    <quality offsamples="4" numslices="16" numstacks="8"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="{rgb(PALETTE.sky_top)}"
             rgb2="{rgb(PALETTE.sky_horizon)}" width="64" height="64"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="{rgb(PALETTE.floor_light)}"
             rgb2="{rgb(PALETTE.floor_dark)}" width="256" height="256"/>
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
        moment_arrow_length, field_arrow_scale, field_anchor: See `style.drawn_scales` (the same
            defaults as the MCAP and Rerun recordings).

    Raises:
        NotAvailableError: No OpenGL backend works here.
        ValueError: A size is not an even number in [16, 4096], a desired path is not (n, 3), or an
            obstacle's kind is unknown.
    """

    def __init__(self, info: RecordingInfo, width: int, height: int, *,
                 moment_arrow_length: float | None = None, field_arrow_scale: float | None = None,
                 field_anchor: np.ndarray | None = None):
        if not valid_image_size(width, height):
            raise ValueError(f"width and height must be even numbers of pixels in [{MIN_IMAGE_SIDE}, "
                             f"{MAX_IMAGE_SIDE}], found {width!r} x {height!r}")
        self.info = info
        self.width, self.height = int(width), int(height)
        scales = drawn_scales(info, moment_arrow_length=moment_arrow_length, field_arrow_scale=field_arrow_scale,
                              field_anchor=field_anchor)
        length = scales.length
        self._moment_len = scales.moment_length
        self._field_scale = scales.field_scale
        self._anchor = scales.field_anchor
        self._thickness = scales.thickness
        self._radius = 0.5 * scales.thickness
        # MuJoCo's arrow width is the shaft's radius; it sizes the head itself
        self._moment_shaft = 0.5 * STYLE.moment.shaft_diameter * scales.thickness  # [m]
        self._field_shaft = 0.5 * STYLE.field.shaft_diameter * scales.thickness  # [m]
        check_obstacles(info)  # refused at open, not at the first frame
        self._path = self._path_points(info)
        region = reach_region(info, self._anchor)
        self.view = fit_view(region, self.width / self.height, top=CAPTION_BAND, bottom=LEGEND_BAND)
        wall = info.lumen_wall
        self._contact_scale = STYLE.contact_force_scale.per_unit(length)  # [m/N]
        self._contact_shaft = 0.5 * STYLE.contact_force.shaft_diameter * scales.thickness  # [m]
        lowest = float(region[:, 2].min()) if wall is None else min(float(region[:, 2].min()),
                                                                    float(wall.vertices[:, 2].min()))
        xml = scene_xml(self.width, self.height, self.view.lookat, lowest - 0.1 * length, length)
        model = mujoco.MjModel.from_xml_string(xml) if wall is None else _with_lumen(xml, wall)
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
        pad = 4 + 2.0 * self._moment_shaft / float(np.min(depth)) * self.height / (2 * math.tan(math.radians(FOVY_DEG) / 2))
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
        path = desired_path(info)
        if path is None:
            return None
        step = max(1, math.ceil((len(path) - 1) / MAX_PATH_SEGMENTS))
        return np.concatenate([path[::step], path[-1:]]) if len(path) > 1 else path

    def _geom_count(self) -> int:
        info = self.info
        path = 0 if self._path is None else len(self._path) - 1
        contacts = 2 * MAX_CONTACTS if info.lumen_wall is not None else 0
        return (len(info.body_names) + 2 * len(info.magnets) + len(info.obstacles) + path + 2 + contacts
                + 2 * len(info.external_magnets))

    def _add_geoms(self, scene: mujoco.MjvScene, frame: Frame) -> None:
        info = self.info
        add = _GeomAdder(scene)
        base_rot = quat_to_matrix(info.base_quaternion)
        r0 = float(info.body_radii[0]) if len(info.body_names) else self._radius
        half = [s * r0 for s in STYLE.clamp.size]  # the clamp's size is in first-body diameters
        add.solid(mujoco.mjtGeom.mjGEOM_BOX, half, np.asarray(info.base_position, float) - half[2] * base_rot[:, 2],
                  base_rot, STYLE.clamp.rgba)
        for ob in info.obstacles:
            self._add_obstacle(add, ob)
        if self._path is not None:
            for a, b in zip(self._path[:-1], self._path[1:]):
                add.connector(mujoco.mjtGeom.mjGEOM_CAPSULE, 0.5 * STYLE.path.width * self._thickness, a, b,
                              STYLE.path.rgba)
        rots = [quat_to_matrix(q) for q in frame.body_quaternions]
        for p, rot, r, h in zip(frame.body_positions, rots, info.body_radii, info.body_lengths):
            add.solid(mujoco.mjtGeom.mjGEOM_CAPSULE, [r, h / 2, 0.0], p + 0.5 * h * rot[:, 2], rot, STYLE.link.rgba)
        for m, centre in zip(info.magnets, frame.magnet_positions):
            rot = rots[m.body_index] if m.body_index >= 0 else base_rot
            band = max(m.diameter / 2, self._radius_at(m)) * STYLE.magnet_band  # just outside the surface
            add.solid(mujoco.mjtGeom.mjGEOM_CYLINDER, [band, m.length / 2, 0.0], centre, rot, STYLE.magnet.rgba)
        self._add_moments(add, frame)
        self._add_external(add, frame)
        tip = self._anchor + self._field_scale * np.asarray(frame.field, dtype=float)
        if np.all(np.isfinite(tip)) and np.linalg.norm(tip - self._anchor) > 1e-3 * self._moment_len:
            add.connector(mujoco.mjtGeom.mjGEOM_ARROW, self._field_shaft, self._anchor, tip, STYLE.field.rgba)
        if info.lumen_wall is not None:
            self._add_contacts(add, frame)

    def _add_contacts(self, add: _GeomAdder, frame: Frame) -> None:
        """A ball at each loaded wall contact and an arrow along its normal that ends there (out of
        the wall, outside the tentacle), ∝ its force (the largest `MAX_CONTACTS` forces)."""
        points, normals, forces = loaded_contacts(frame)
        keep = np.argsort(-forces, kind="stable")[:MAX_CONTACTS]
        radius = 0.5 * STYLE.contact.diameter * self._thickness
        for i in keep:
            if not (np.all(np.isfinite(points[i])) and math.isfinite(forces[i])):
                continue
            add.solid(mujoco.mjtGeom.mjGEOM_SPHERE, [radius, 0.0, 0.0], points[i], np.eye(3), STYLE.contact.rgba)
            tail = points[i] - self._contact_scale * forces[i] * normals[i]
            if np.all(np.isfinite(tail)) and np.linalg.norm(tail - points[i]) > 1e-3 * self._moment_len:
                add.connector(mujoco.mjtGeom.mjGEOM_ARROW, self._contact_shaft, tail, points[i],
                              STYLE.contact_force.rgba)

    def _add_moments(self, add: _GeomAdder, frame: Frame) -> list[np.ndarray]:
        """Add the moment arrows; their tails and tips [m]."""
        ends = []
        for centre, moment in zip(frame.magnet_positions, frame.magnet_moments):
            norm = float(np.linalg.norm(moment))
            if norm > 0 and math.isfinite(norm) and np.all(np.isfinite(centre)):
                tip = centre + self._moment_len * np.asarray(moment) / norm
                add.connector(mujoco.mjtGeom.mjGEOM_ARROW, self._moment_shaft, centre, tip, STYLE.moment.rgba)
                ends += [np.asarray(centre, dtype=float), tip]
        return ends

    def _add_external(self, add: _GeomAdder, frame: Frame) -> None:
        """Each external magnet (``[[field.dipole]]``, a robot-held EPM): a box whose local z is its
        moment (`STYLE.epm`) and the moment's arrow."""
        if not self.info.external_magnets or frame.external_positions is None:
            return
        half = [0.5 * e * self._thickness for e in STYLE.epm.size]
        for centre, moment in zip(np.asarray(frame.external_positions, float).reshape(-1, 3),
                                  np.asarray(frame.external_moments, float).reshape(-1, 3)):
            norm = float(np.linalg.norm(moment))
            if not (norm > 0 and math.isfinite(norm) and np.all(np.isfinite(centre))):
                continue
            z = moment / norm
            x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
            x /= np.linalg.norm(x)
            add.solid(mujoco.mjtGeom.mjGEOM_BOX, half, centre, np.column_stack([x, np.cross(z, x), z]),
                      STYLE.epm.rgba)
            add.connector(mujoco.mjtGeom.mjGEOM_ARROW, self._moment_shaft, centre,
                          centre + (half[2] + self._moment_len) * z, STYLE.external_moment.rgba)

    def _radius_at(self, magnet) -> float:
        """Section radius [m] of the body that carries `magnet` (the first body's for the clamp's)."""
        radii = self.info.body_radii
        return float(radii[max(magnet.body_index, 0)]) if len(radii) else self._radius

    @staticmethod
    def _add_obstacle(add: _GeomAdder, ob) -> None:
        rot = quat_to_matrix(ob.quaternion)
        size = np.asarray(ob.size, dtype=float)
        rgba = STYLE.obstacle.rgba
        if ob.kind == "box":
            add.solid(mujoco.mjtGeom.mjGEOM_BOX, size, ob.position, rot, rgba)
        elif ob.kind == "capsule":
            add.solid(mujoco.mjtGeom.mjGEOM_CAPSULE, [size[0], size[1], 0.0], ob.position, rot, rgba)
        else:  # a plane, as a thin slab: MuJoCo's plane is drawn infinite and one-sided
            add.solid(mujoco.mjtGeom.mjGEOM_BOX, [size[0], size[1], 0.5 * STYLE.plane_thickness], ob.position, rot,
                      rgba)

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
        text_colour = rgba8(PALETTE.caption_text)
        draw.rectangle([0, 0, self.width, 2 * pad + line_h * len(lines)], fill=rgba8(PALETTE.caption_band))
        for k, text in enumerate(lines):
            draw.text((pad, pad + k * line_h), text, fill=text_colour, font=font)
        # legend of the arrows, bottom left
        y = self.height - pad - line_h
        x = pad
        legend = [("field B", STYLE.field.rgba), ("magnet moment m", STYLE.moment.rgba)]
        if self.info.lumen_wall is not None:
            legend.append(("wall contact force", STYLE.contact_force.rgba))
        for label, rgba in legend:
            colour = rgba8(rgba)[:3]
            draw.rectangle([x, y + line_h // 2 - 2, x + 3 * pad, y + line_h // 2 + 2], fill=colour)
            x += 4 * pad
            draw.text((x, y), label, fill=text_colour, font=font)
            x += round(draw.textlength(label, font=font)) + 3 * pad
        return np.asarray(picture)


def _with_lumen(xml: str, wall) -> mujoco.MjModel:
    """The backdrop `xml` compiled with the lumen's wall `wall` (`base.LumenMesh`) added: a
    translucent mesh geom (`STYLE.lumen_wall`) that collides with nothing."""
    spec = mujoco.MjSpec.from_string(xml)
    mesh = spec.add_mesh(name=LUMEN_GEOM, uservert=wall.vertices.ravel().tolist(),
                         userface=wall.faces.ravel().tolist())
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # drawn only: any inertia will do
    spec.worldbody.add_geom(name=LUMEN_GEOM, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=LUMEN_GEOM,
                            rgba=list(STYLE.lumen_wall.rgba), contype=0, conaffinity=0)
    return spec.compile()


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
