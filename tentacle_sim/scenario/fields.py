"""A scenario's ``[field]`` table: keyframed and rotating homogeneous fields, their seeded error,
and external magnets and coils (``[[field.dipole]]``, ``[[field.coil]]``). See
`tentacle_sim.scenario.reader` for the whole schema; every bound comes from `tentacle_sim.magnetics`.
"""

from __future__ import annotations

import math

import numpy as np

from tentacle_sim.errors import InputError
from tentacle_sim.geometry.vectors import unit_vector as _direction
from tentacle_sim.magnetics.external import MAX_COIL_CURRENT, MAX_DIPOLE_MOMENT, ExternalMagnet, ExternalMagnets
from tentacle_sim.magnetics.sequences import INTERPOLATIONS, KeyframeField, RotatingField
from tentacle_sim.magnetics.sources import (FIELD_LIMIT, MAX_FIELD, MAX_RELATIVE_ERROR, MAX_SEED, MIN_NOISE_INTERVAL,
                                            NOISE_INTERVAL_LIMIT, RELATIVE_ERROR_LIMIT, FieldError)
from tentacle_sim.design.limits import MAX_POSITION, within_reach
from tentacle_sim.scenario.model import NAME_PATTERN
from tentacle_sim.tomlio import TableReader, check_number

__all__ = ["read_field", "keyframe_rows", "check_times", "require"]

_FIELD_KEYS = ("interpolation", "keyframes", "rotating", "error", "dipole", "coil")
_DIPOLE_KEYS = ("name", "keyframes", "interpolation")
_COIL_KEYS = ("name", "position", "moment_per_ampere", "currents", "interpolation")

_ROTATING_KEYS = ("axis", "rate_deg", "magnitude", "initial", "start", "stop")
_ERROR_KEYS = ("relative", "noise", "noise_interval", "seed")


def require(t: TableReader, name: str, expected: str) -> None:
    if not t.has(name):
        raise t.error(name, expected, "<missing key>")


def keyframe_rows(t: TableReader, name: str, width: int, units: tuple[str, ...], *, min_rows: int = 1) -> np.ndarray:
    """An array of `width`-number rows, every entry checked; shape (n, width)."""
    key = t.key(name)
    value = t.raw(name)
    layout = "[" + ", ".join(units) + "]"
    if not isinstance(value, list) or len(value) < min_rows:
        raise InputError(t.source, key, f"a list of at least {min_rows} rows {layout}", value)
    out = np.empty((len(value), width))
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != width:
            raise InputError(t.source, f"{key}[{i}]", f"a row of {width} numbers {layout}", row)
        for j, entry in enumerate(row):
            out[i, j] = check_number(entry, t.source, f"{key}[{i}][{j}]", unit=units[j].split(" ")[-1])
    return out


def check_times(t: TableReader, name: str, times: np.ndarray) -> None:
    key = t.key(name)
    for i, ti in enumerate(times):
        if ti < 0:
            raise InputError(t.source, f"{key}[{i}][0]", "a time >= 0 [s]", float(ti))
        if i and ti <= times[i - 1]:
            raise InputError(t.source, f"{key}[{i}][0]",
                             f"a time > {times[i - 1]:g} s (keyframe times strictly increasing)", float(ti))



def read_field(t: TableReader):
    t.check_keys(_FIELD_KEYS)
    interpolation = t.string("interpolation", "linear")
    if interpolation not in INTERPOLATIONS:
        raise t.error("interpolation", "one of " + ", ".join(f'"{v}"' for v in INTERPOLATIONS), interpolation)
    keyframes = None
    if t.has("keyframes"):
        rows = keyframe_rows(t, "keyframes", 4, ("t s", "Bx T", "By T", "Bz T"))
        check_times(t, "keyframes", rows[:, 0])
        with np.errstate(over="ignore"):  # 1e308 components: an infinite norm, refused just below
            norms = np.linalg.norm(rows[:, 1:], axis=1)
        for i, b in enumerate(norms):
            if b > MAX_FIELD:
                raise InputError(t.source, f"{t.key('keyframes')}[{i}]",
                                 FIELD_LIMIT, rows[i].tolist())
        keyframes = KeyframeField(rows[:, 0], rows[:, 1:], interpolation)
    rotating = _read_rotating(t.sub("rotating")) if t.has("rotating") else None
    error = FieldError()
    if t.has("error"):
        e = t.sub("error")
        e.check_keys(_ERROR_KEYS)
        error = FieldError(relative=_relative_error(e, "relative"),
                           seed=_seed(e),
                           noise=_relative_error(e, "noise"),
                           noise_interval=_noise_interval(e))
    return keyframes, rotating, error, _read_dipoles(t, interpolation)


def _noise_interval(t: TableReader) -> float:
    value = t.number("noise_interval", 0.01, positive=True, unit="s")
    if value < MIN_NOISE_INTERVAL:
        raise t.error("noise_interval", NOISE_INTERVAL_LIMIT, value)
    return value


def _relative_error(t: TableReader, name: str) -> float:
    value = t.number(name, 0.0, nonnegative=True)
    if value > MAX_RELATIVE_ERROR:
        raise t.error(name, RELATIVE_ERROR_LIMIT, value)
    return value


def _read_dipoles(t: TableReader, default_interpolation: str) -> ExternalMagnets:
    """The ``[[field.dipole]]`` tables: keyframed external point dipoles."""
    out, names = [], {}
    for i, d in enumerate(t.tables("dipole")):
        name, interpolation = _source_header(d, _DIPOLE_KEYS, f"dipole_{i}", names, default_interpolation)
        require(d, "keyframes", "rows [t s, x m, y m, z m, mx A m^2, my A m^2, mz A m^2]")
        rows = keyframe_rows(d, "keyframes", 7, ("t s", "x m", "y m", "z m", "mx A m^2", "my A m^2", "mz A m^2"))
        check_times(d, "keyframes", rows[:, 0])
        for k, row in enumerate(rows):
            if not within_reach(row[1:4]):
                raise InputError(t.source, f"{d.key('keyframes')}[{k}]",
                                 f"a position within {MAX_POSITION:g} m of the origin", row.tolist())
            moment = float(np.linalg.norm(row[4:] / max(np.abs(row[4:]).max(), 1e-300))) * np.abs(row[4:]).max()
            if not 0.0 < moment <= MAX_DIPOLE_MOMENT:
                raise InputError(t.source, f"{d.key('keyframes')}[{k}]",
                                 f"a non-zero moment of at most {MAX_DIPOLE_MOMENT:g} A m^2 (columns 5-7)",
                                 row.tolist())
        out.append(ExternalMagnet(name, rows[:, 0], rows[:, 1:4], rows[:, 4:], interpolation,
                                  d.key("keyframes")))
    out += _read_coils(t, default_interpolation, names)
    return ExternalMagnets(tuple(out))


def _source_header(t: TableReader, keys: tuple, default_name: str, names: dict, default_interpolation: str):
    """Keys, a unique name (recorded in `names`) and the interpolation of a dipole or coil table."""
    t.check_keys(keys)
    name = t.string("name", default_name)
    if not NAME_PATTERN.fullmatch(name):
        raise t.error("name", "a name of 1 to 100 characters without slashes or control characters", name)
    if name in names:
        raise t.error("name", f"a name not used by {names[name]}", name)
    names[name] = t.key("name").rsplit(".", 1)[0]
    interpolation = t.string("interpolation", default_interpolation)
    if interpolation not in INTERPOLATIONS:
        raise t.error("interpolation", "one of " + ", ".join(f'"{v}"' for v in INTERPOLATIONS), interpolation)
    return name, interpolation


def _read_coils(t: TableReader, default_interpolation: str, names: dict) -> list:
    """The ``[[field.coil]]`` tables: fixed point dipoles with moment = calibration x current.

    The field and its gradient at any point are then linear in the currents (the calibration of an
    electromagnetic navigation system, to its dipole term); interpolating the current or the
    moment is the same, since every interpolation here is homogeneous in the data.
    """
    out = []
    for i, c in enumerate(t.tables("coil")):
        name, interpolation = _source_header(c, _COIL_KEYS, f"coil_{i}", names, default_interpolation)
        for key, what in (("position", "the coil's centre [m], world frame"),
                          ("moment_per_ampere", "the coil's dipole moment per ampere [A m^2/A], world frame"),
                          ("currents", "rows [t s, I A]")):
            require(c, key, what)
        position = c.vector("position", 3)
        if not within_reach(position):
            raise c.error("position", f"a position within {MAX_POSITION:g} m of the origin", position.tolist())
        per_ampere = c.vector("moment_per_ampere", 3, nonzero=True)
        rows = keyframe_rows(c, "currents", 2, ("t s", "I A"))
        check_times(c, "currents", rows[:, 0])
        worst = int(np.argmax(np.abs(rows[:, 1])))
        if abs(rows[worst, 1]) > MAX_COIL_CURRENT:
            raise InputError(t.source, f"{c.key('currents')}[{worst}]", f"a current of at most {MAX_COIL_CURRENT:g} A",
                             rows[worst].tolist())
        moments = rows[:, 1:2] * per_ampere[None, :]
        if np.abs(moments).max() > MAX_DIPOLE_MOMENT:
            raise c.error("moment_per_ampere", f"a calibration whose moment stays at most {MAX_DIPOLE_MOMENT:g} A m^2 "
                          "at the largest current", per_ampere.tolist())
        out.append(ExternalMagnet(name, rows[:, 0], np.repeat(position[None, :], len(rows), axis=0), moments,
                                  interpolation, c.key("position")))
    return out


def _seed(t: TableReader) -> int:
    seed = t.integer("seed", 0, minimum=0)
    if seed > MAX_SEED:
        raise t.error("seed", "a seed in [0, 2^63 - 1]", f"<an integer of {len(str(seed))} digits>")
    return seed




def _read_rotating(t: TableReader) -> RotatingField:
    t.check_keys(_ROTATING_KEYS)
    for key in ("axis", "rate_deg", "magnitude", "initial"):
        require(t, key, "axis, rate_deg [deg/s], magnitude [T] and initial (a direction)")
    axis = t.vector("axis", 3, nonzero=True)
    initial = t.vector("initial", 3, nonzero=True)
    if np.linalg.norm(np.cross(_direction(axis), _direction(initial))) < 1e-9:
        raise t.error("initial", "an initial field direction not parallel to axis", t.raw("initial"))
    rate_deg = t.number("rate_deg", unit="deg/s")
    magnitude = t.number("magnitude", nonnegative=True, unit="T")
    if magnitude > MAX_FIELD:
        raise t.error("magnitude", FIELD_LIMIT, magnitude)
    start = t.number("start", 0.0, nonnegative=True, unit="s")
    stop = math.inf
    if t.has("stop"):
        stop = t.number("stop", unit="s")
        if stop <= start:
            raise t.error("stop", f"a stop time > start ({start:g} s)", stop)
    return RotatingField(axis, math.radians(rate_deg), magnitude, initial, start, stop)


