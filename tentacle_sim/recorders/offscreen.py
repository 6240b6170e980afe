"""Headless OpenGL: render a MuJoCo scene into an RGB array, without a display.

``mujoco.Renderer`` takes its OpenGL backend from ``MUJOCO_GL`` once, when ``mujoco`` is first
imported, and falls back to GLFW (which needs a display). tentacle_sim imports mujoco long
before a video is asked for, so setting ``MUJOCO_GL`` then has no effect; this module picks the
backend itself when a renderer is made: the one ``MUJOCO_GL`` names (``egl``, ``osmesa`` or
``glfw``), else EGL, else OSMesa. It then renders the way ``mujoco.Renderer`` does (an offscreen
framebuffer of an ``MjrContext``, ``mjr_render``, ``mjr_readPixels``).

OSMesa can follow a failed EGL only while PyOpenGL has not fixed its platform yet (it does so
the first time it is used, for EGL too); set ``MUJOCO_GL=osmesa`` to use OSMesa directly.
"""

from __future__ import annotations

import functools
import importlib
import os
import sys

import mujoco
import numpy as np

from tentacle_sim.errors import NotAvailableError

__all__ = ["BACKENDS", "OffscreenRenderer", "open_gl_context", "MIN_IMAGE_SIDE", "MAX_IMAGE_SIDE", "valid_image_size"]

MIN_IMAGE_SIDE = 16
"""Smallest image side [pixels] (video encoders work on 16-pixel macroblocks)."""

MAX_IMAGE_SIDE = 4096
"""Largest image side [pixels] (offscreen buffers and encoders beyond this are not portable)."""


def valid_image_size(width, height) -> bool:
    """Whether (width, height) are even whole numbers of pixels in [MIN_IMAGE_SIDE, MAX_IMAGE_SIDE]."""
    return all(int(v) == v and MIN_IMAGE_SIDE <= v <= MAX_IMAGE_SIDE and v % 2 == 0 for v in (width, height))

BACKENDS = ("egl", "osmesa")
"""Headless backends tried in order when ``MUJOCO_GL`` names none."""

_NAMED = ("egl", "osmesa", "glfw")


def _backends_to_try() -> tuple[str, ...]:
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    return (requested,) if requested in _NAMED else BACKENDS


def _open(backend: str, width: int, height: int):
    """A current GL context of `backend` with a `width` x `height` default framebuffer [pixels]."""
    platform = os.environ.get("PYOPENGL_PLATFORM")
    try:
        module = importlib.import_module(f"mujoco.{backend}")
        context = _owned(module.GLContext)(width, height)
    except BaseException:
        # mujoco.egl sets PYOPENGL_PLATFORM=egl on import, which mujoco.osmesa then refuses
        if platform is None:
            os.environ.pop("PYOPENGL_PLATFORM", None)
        raise
    context.make_current()
    return context


@functools.cache
def _owned(cls: type) -> type:
    """`cls` without its ``__del__``: `OffscreenRenderer.close` frees the context (as
    ``mujoco.Renderer`` does), and a context whose creation failed prints no error when collected."""
    return type(f"_Owned{cls.__name__}", (cls,), {"__del__": lambda self: None})


def _opengl_platform_other_than(name: str) -> bool:
    """Whether PyOpenGL has fixed its platform (it does at first use) to one other than `name`."""
    loaded = sys.modules.get("OpenGL.platform")
    platform = getattr(loaded, "PLATFORM", None)
    return platform is not None and name not in type(platform).__name__.lower()


def _first_sentence(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    head, dot, _ = text.partition(". ")
    return head + dot.strip()


def open_gl_context(width: int, height: int) -> tuple[str, object]:
    """Open a current OpenGL context for offscreen rendering.

    Args:
        width: Framebuffer width [pixels].
        height: Framebuffer height [pixels].

    Returns:
        (backend name, context); the context has ``make_current()`` and ``free()``.

    Raises:
        NotAvailableError: No backend works here; the message names each one tried and why.
    """
    reasons = []
    for backend in _backends_to_try():
        if backend == "osmesa" and _opengl_platform_other_than("osmesa"):
            reasons.append("osmesa: not tried, PyOpenGL has loaded another platform in this process "
                           "(set MUJOCO_GL=osmesa to use OSMesa)")
            continue
        try:
            return backend, _open(backend, width, height)
        except Exception as exc:  # ImportError, OSError, EGL/GLFW errors: all mean "not here"
            reasons.append(f"{backend}: {_first_sentence(exc)}")
    raise NotAvailableError(
        "no headless OpenGL for video rendering (" + "; ".join(reasons) + "); install Mesa's EGL "
        "(libegl1) or OSMesa (libosmesa6), or set MUJOCO_GL to a backend that works here")


class OffscreenRenderer:
    """Renders an `mujoco.MjvScene` of `model` into RGB arrays.

    Args:
        model: The model whose scene is drawn (lights, static geoms, visual settings). Its
            ``vis.global_.offwidth`` and ``offheight`` must be at least `width` and `height`.
        width: Image width [pixels].
        height: Image height [pixels].
        max_geom: Room in the scene for geoms (the model's and those added per frame).

    Raises:
        NotAvailableError: No OpenGL backend works here (see `open_gl_context`).
        ValueError: The image is larger than the model's offscreen buffer.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, *, max_geom: int = 1000):
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(f"image {width}x{height} exceeds the model's offscreen buffer "
                             f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} [pixels]")
        self.model = model
        self.width, self.height = int(width), int(height)
        self.backend, self._gl = open_gl_context(self.width, self.height)
        self._mjr = None
        try:
            self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        except BaseException:
            self.close()
            raise
        self.data = mujoco.MjData(model)
        mujoco.mj_forward(model, self.data)  # poses of the model's own geoms
        self.scene = mujoco.MjvScene(model, maxgeom=int(max_geom))
        self.option = mujoco.MjvOption()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def update_scene(self, camera: mujoco.MjvCamera) -> mujoco.MjvScene:
        """Fill the scene with the model's geoms and lights seen from `camera`; add geoms after."""
        mujoco.mjv_updateScene(self.model, self.data, self.option, None, camera,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self.scene)
        return self.scene

    def render(self, region: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """The scene as an image, top row first, uint8 (a new array).

        Args:
            region: (left, top, width, height) [pixels] of the part to read back, from the
                image's top-left corner; None for the whole image, shape (height, width, 3).
        """
        if self._mjr is None:
            raise RuntimeError("OffscreenRenderer: render() after close()")
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self.scene, self._mjr)
        if region is None:
            mujoco.mjr_readPixels(self._pixels, None, self._rect, self._mjr)
            return np.flipud(self._pixels).copy()
        left, top, width, height = region
        pixels = np.empty((height, width, 3), dtype=np.uint8)
        # OpenGL counts rows from the bottom
        mujoco.mjr_readPixels(pixels, None, mujoco.MjrRect(left, self.height - top - height, width, height),
                              self._mjr)
        return np.flipud(pixels)

    def close(self) -> None:
        """Free the GL resources; safe to call twice."""
        if self._mjr is not None:
            self._gl.make_current()
            self._mjr.free()
            self._mjr = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None
