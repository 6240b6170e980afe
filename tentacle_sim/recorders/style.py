"""The one palette and style table of every recorder: MCAP (Foxglove), Rerun (.rrd) and the video/PNG renderer.

Each recorder draws the same items (the tentacle, its magnets and their moments, the field, the
external magnets, obstacles, the desired path, a lumen's wall and its contacts) with the values
written here, and only here:

- colours are RGBA in 0..1 (`Rgba`); Rerun takes them as 8 bits per channel (`rgba8`);
- sizes of lines, arrows and spheres are in units of the tentacle's *thickness*, its mean section
  diameter [m] (`Scales.thickness`); a line's `width` is its full width (MCAP's line thickness,
  twice Rerun's radius);
- the drawn lengths of arrows are in tentacle lengths (`ArrowScale`); `drawn_scales` turns the
  table into metres for one recording, and is where the recorders' ``moment_arrow_length``,
  ``field_arrow_scale`` and ``field_anchor`` arguments are documented.

The values are the ones the MCAP recorder wrote before this table existed, so its output is the
same to the byte. Where another recorder drew differently, it adopted the MCAP value; what it drew
before is noted at the entry ("was ..."). Entries marked *not drawn yet* are for coming features
(external magnets as oriented boxes).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import TypeVar

import numpy as np

from tentacle_sim.recorders.base import RecordingInfo

__all__ = ["PALETTE", "STYLE", "ArrowScale", "ArrowStyle", "BoxStyle", "LineStyle", "Palette", "Rgba", "Scales",
           "SphereStyle", "Style", "SurfaceStyle", "drawn_scales", "rgba8", "tentacle_length"]

Rgba = tuple[float, float, float, float]
"""A colour: red, green, blue, opacity, each in 0..1."""
_T = TypeVar("_T")


@dataclass(frozen=True)
class Palette:
    """Every colour a recorder uses (RGBA, 0..1).

    Attributes:
        tentacle: The tentacle (MCAP centreline strip; Rerun body capsules and centreline, which
            Rerun coloured by itself before; video body capsules).
        magnet: The embedded magnets, and the external magnets' spheres. Was (0.35, 0.35, 0.4) in
            the video (a dark band).
        moment: Magnet moment arrows (Rerun: was (230, 25, 25)/255, now 0.1 -> 26/255).
        field: The applied field's arrow (Rerun: was (25, 102, 242)/255, now 26 for red).
        obstacle: Obstacles, translucent. Was opacity 0.35 in the video.
        path: The desired path. Was (0.95, 0.75, 0.1) in the video; Rerun: was (242, 204, 25)/255,
            now 26 for blue.
        clamp: The clamp block at the base (video only).
        lumen_wall: A lumen's wall, translucent (opacity 0.25).
        contact: Contact points between the tentacle and a lumen's wall.
        contact_force: Contact-force arrows.
        external_magnet: External permanent magnets drawn as oriented boxes (not drawn yet; today
            they are spheres of `magnet`).
        caption_band: The video caption's background.
        caption_text: The video caption's text and the legend's labels.
        sky_top, sky_horizon: The video sky's gradient (opacity unused).
        floor_light, floor_dark: The video floor's checker squares (opacity unused).
    """

    tentacle: Rgba = (0.85, 0.55, 0.35, 1.0)
    magnet: Rgba = (0.6, 0.6, 0.65, 1.0)
    moment: Rgba = (0.9, 0.1, 0.1, 1.0)
    field: Rgba = (0.1, 0.4, 0.95, 1.0)
    obstacle: Rgba = (0.5, 0.8, 0.5, 0.5)
    path: Rgba = (0.95, 0.8, 0.1, 1.0)
    clamp: Rgba = (0.45, 0.45, 0.5, 1.0)
    lumen_wall: Rgba = (0.85, 0.55, 0.55, 0.25)
    contact: Rgba = (1.0, 0.15, 0.15, 1.0)
    contact_force: Rgba = (0.75, 0.1, 0.55, 1.0)
    external_magnet: Rgba = (0.6, 0.6, 0.65, 1.0)
    caption_band: Rgba = (1.0, 1.0, 1.0, 190 / 255)
    caption_text: Rgba = (20 / 255, 20 / 255, 20 / 255, 1.0)
    sky_top: Rgba = (1.0, 1.0, 1.0, 1.0)
    sky_horizon: Rgba = (0.82, 0.86, 0.92, 1.0)
    floor_light: Rgba = (0.94, 0.94, 0.94, 1.0)
    floor_dark: Rgba = (0.88, 0.88, 0.9, 1.0)


PALETTE = Palette()


@dataclass(frozen=True)
class LineStyle:
    """A polyline.

    Attributes:
        rgba: Colour.
        width: Full width in tentacle thicknesses [-] (Rerun's radius is half of it).
    """

    rgba: Rgba
    width: float


@dataclass(frozen=True)
class SurfaceStyle:
    """A solid drawn at its own size (tentacle bodies, magnets, obstacles, a lumen wall).

    Attributes:
        rgba: Colour; an opacity below 1 draws it translucent.
    """

    rgba: Rgba


@dataclass(frozen=True)
class SphereStyle:
    """A ball marking a point.

    Attributes:
        rgba: Colour.
        diameter: Diameter in tentacle thicknesses [-].
    """

    rgba: Rgba
    diameter: float


@dataclass(frozen=True)
class BoxStyle:
    """An oriented box.

    Attributes:
        rgba: Colour.
        size: Full edge lengths (local x, y, z) in tentacle thicknesses [-], where the recording
            does not give the box's own size.
    """

    rgba: Rgba
    size: tuple[float, float, float]


@dataclass(frozen=True)
class ArrowStyle:
    """An arrow (MCAP draws all of it; Rerun and MuJoCo take the shaft's size and size the head themselves).

    Attributes:
        rgba: Colour.
        shaft_diameter: In tentacle thicknesses [-] (Rerun's radius and the video's arrow width
            are half of it).
        head_diameter: In tentacle thicknesses [-].
        head_length: The head's greatest length in tentacle thicknesses [-].
        head_fraction: The head's greatest length as a fraction of the arrow's [-].
    """

    rgba: Rgba
    shaft_diameter: float = 0.3
    head_diameter: float = 0.8
    head_length: float = 3.0
    head_fraction: float = 0.3

    def head(self, length: float, thickness: float) -> float:
        """Length of the head [m] of an arrow `length` [m] long, for a tentacle `thickness` [m] thick."""
        return min(self.head_fraction * length, self.head_length * thickness)


@dataclass(frozen=True)
class ArrowScale:
    """How long a vector's arrow is drawn: `lengths` tentacle lengths for a vector of magnitude `reference`.

    Attributes:
        lengths: Drawn length in tentacle lengths [-] of a vector of magnitude `reference`.
        reference: The magnitude drawn that long, in the vector's unit (T for the field, N for
            a force).
    """

    lengths: float
    reference: float

    def per_unit(self, length: float) -> float:
        """Drawn length per unit of the vector [m per T, m per N], for a tentacle `length` [m] long."""
        return self.lengths * length / self.reference


@dataclass(frozen=True)
class Style:
    """What each item is drawn with (colours from `PALETTE`).

    Attributes:
        tentacle: MCAP's centreline strip, as wide as the tentacle.
        centreline: Rerun's centreline, a thin line over the body capsules (radius 0.1 thickness).
        link: The tentacle's bodies (Rerun and video capsules of their own radius and length).
        clamp: The clamp block at the base, its top face at the base (video only); `size` in
            first-body diameters, not thicknesses.
        magnet: The embedded magnets (MCAP and Rerun: cylinders of their own size; video: a band
            round the tentacle, `magnet_band` times the larger of the magnet's and the body's
            radius, so that it shows just outside the surface).
        magnet_band: See `magnet` [-].
        moment: Magnet moment arrows.
        field: The field arrow.
        external_magnet: External magnets today: a ball at the centre.
        external_moment: External magnets' moment arrows. Rerun: shaft radius was 0.3 thickness.
        epm: External permanent magnets as oriented boxes along their moment (the video; MCAP and
            Rerun draw `external_magnet` and `external_moment`).
        obstacle: Obstacles.
        plane_thickness: A plane obstacle is drawn as a slab this thick [m]. Rerun: was 0 (a flat
            box); video: was 2e-3 of the plane's larger half-size.
        path: The desired path (Rerun radius 0.125, video tube radius 0.125 thickness).
        lumen_wall: A lumen's wall: its cavity surface mesh (MCAP triangle list, Rerun Mesh3D,
            video mesh geom).
        contact: The lumen wall's contacts that carry a force: balls (MCAP spheres, Rerun points,
            video spheres).
        contact_force: Their normal forces: arrows along the contact normal ending at the contact
            (the wall's push on the tentacle, coming out of the wall).
        moment_length: Drawn length of a moment arrow, in tentacle lengths [-] (moments are
            drawn with a fixed length, whatever their magnitude).
        external_moment_length: Drawn length of an external magnet's moment arrow, in moment
            arrow lengths [-].
        field_scale: The field arrow's length: half a tentacle length per 20 mT.
        contact_force_scale: A contact-force arrow's length: half a tentacle length per 10 mN
            (`ArrowScale.per_unit` gives m per N).
        field_anchor: The field arrow's tail, from the base along world +x, in tentacle
            lengths [-].
    """

    tentacle: LineStyle = LineStyle(PALETTE.tentacle, 1.0)
    centreline: LineStyle = LineStyle(PALETTE.tentacle, 0.2)
    link: SurfaceStyle = SurfaceStyle(PALETTE.tentacle)
    clamp: BoxStyle = BoxStyle(PALETTE.clamp, (1.6, 1.6, 0.5))
    magnet: SurfaceStyle = SurfaceStyle(PALETTE.magnet)
    magnet_band: float = 1.06
    moment: ArrowStyle = ArrowStyle(PALETTE.moment)
    field: ArrowStyle = ArrowStyle(PALETTE.field)
    external_magnet: SphereStyle = SphereStyle(PALETTE.magnet, 4.0)
    external_moment: ArrowStyle = ArrowStyle(PALETTE.moment)
    epm: BoxStyle = BoxStyle(PALETTE.external_magnet, (4.0, 4.0, 4.0))
    obstacle: SurfaceStyle = SurfaceStyle(PALETTE.obstacle)
    plane_thickness: float = 1e-4
    path: LineStyle = LineStyle(PALETTE.path, 0.25)
    lumen_wall: SurfaceStyle = SurfaceStyle(PALETTE.lumen_wall)
    contact: SphereStyle = SphereStyle(PALETTE.contact, 1.0)
    contact_force: ArrowStyle = ArrowStyle(PALETTE.contact_force)
    moment_length: float = 0.25
    external_moment_length: float = 2.0
    field_scale: ArrowScale = ArrowScale(0.5, 0.02)
    contact_force_scale: ArrowScale = ArrowScale(0.5, 0.01)
    field_anchor: float = 0.4

    def colours(self, convert: Callable[[Rgba], _T]) -> dict[str, _T]:
        """Each entry's colour, item name -> ``convert(rgba)`` (a recorder's own colour type)."""
        return {f.name: convert(getattr(self, f.name).rgba) for f in fields(self)
                if hasattr(getattr(self, f.name), "rgba")}


STYLE = Style()


def rgba8(rgba: Rgba) -> tuple[int, int, int, int]:
    """`rgba` (0..1) as 8 bits a channel (0..255), each rounded to the nearest, half up."""
    return tuple(math.floor(255.0 * c + 0.5) for c in rgba)


def tentacle_length(info: RecordingInfo) -> float:
    """Sum of the body lengths [m]; 0.05 m when the recording has none."""
    length = float(np.sum(info.body_lengths)) if len(info.body_names) else 0.0
    return length if length > 0 else 0.05


@dataclass(frozen=True)
class Scales:
    """The sizes one recording is drawn at [m], from `drawn_scales`.

    Attributes:
        length: The tentacle's length [m].
        thickness: Its mean section diameter [m]: the unit of the style's widths.
        moment_length: Drawn length of a magnet's moment arrow [m].
        external_moment_length: Drawn length of an external magnet's moment arrow [m].
        field_scale: Drawn length of the field arrow per tesla [m/T].
        field_anchor: Tail of the field arrow, world frame [m], shape (3,).
    """

    length: float
    thickness: float
    moment_length: float
    external_moment_length: float
    field_scale: float
    field_anchor: np.ndarray = field(repr=False)


def drawn_scales(info: RecordingInfo, *, moment_arrow_length: float | None = None,
                 field_arrow_scale: float | None = None, field_anchor: np.ndarray | None = None,
                 style: Style = STYLE) -> Scales:
    """The sizes `info` is drawn at, the same in every recorder.

    Args:
        info: The recording.
        moment_arrow_length: Drawn length of a magnet's moment arrow [m]; default (None or 0)
            a quarter of the tentacle's length (`Style.moment_length`).
        field_arrow_scale: Drawn length of the field arrow per tesla [m/T]; default (None or 0)
            half the tentacle's length per 20 mT (`Style.field_scale`).
        field_anchor: Tail of the field arrow, world frame [m], shape (3,); default beside the
            base, offset by 0.4 tentacle lengths along world +x (`Style.field_anchor`).
        style: The style table.
    """
    length = tentacle_length(info)
    moment = moment_arrow_length or style.moment_length * length
    anchor = (np.asarray(field_anchor, dtype=float) if field_anchor is not None
              else np.asarray(info.base_position, dtype=float) + np.array([style.field_anchor * length, 0.0, 0.0]))
    return Scales(
        length=length,
        thickness=2.0 * float(np.mean(info.body_radii)) if len(info.body_names) else 0.001,
        moment_length=moment,
        external_moment_length=style.external_moment_length * moment,
        field_scale=field_arrow_scale or style.field_scale.per_unit(length),
        field_anchor=anchor,
    )
