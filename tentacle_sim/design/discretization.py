"""How a design is cut into the chain's elastic elements (the builder's discretization).

The tentacle is cut at segment boundaries and magnet faces into elastic stretches; each stretch is
divided into elements of about the link length, one rigid body each.
"""

from __future__ import annotations

import math

from tentacle_sim.design.limits import FLUSH, MAX_BODIES
from tentacle_sim.design.model import Design
from tentacle_sim.errors import InputError

__all__ = ["elastic_stretches", "body_count", "check_body_count"]

def elastic_stretches(design: Design) -> list[tuple[float, float, int]]:
    """(start, end, segment index) [m] of every stretch with no magnet in it, clamp outwards.

    The tentacle is cut at segment boundaries and magnet faces; a stretch shorter than `FLUSH`
    is no stretch (the faces touch).
    """
    cuts = sorted({0.0, design.total_length, *[s.end for s in design.segments],
                   *[m.start for m in design.magnets], *[m.end for m in design.magnets]})
    out = []
    for a, b in zip(cuts, cuts[1:]):
        if b - a < FLUSH:
            continue
        mid = 0.5 * (a + b)
        if any(m.start <= mid <= m.end for m in design.magnets):
            continue
        out.append((a, b, design.segment_at(mid).index))
    return out


def _elements(length: float, link_length: float) -> int:
    """Elastic elements a stretch of `length` is cut into (see `tentacle_sim.chain.builder`)."""
    return max(1, round(length / link_length))


def body_count(design: Design, link_length: float | None = None) -> int:
    """Movable rigid bodies `tentacle_sim.chain.builder.chain_layout` makes: one per elastic element.

    Args:
        design: The design.
        link_length: A link length overriding the design's [m] (a scenario's), or None.
    """
    h = design.link_length if link_length is None else link_length
    return sum(_elements(b - a, h) for a, b, _ in elastic_stretches(design))


def _body_count_error(design: Design, source: str, link_length: float | None = None,
                      key: str = "tentacle.link_length") -> InputError | None:
    """An `InputError` when `design` (at `link_length`) makes more than `MAX_BODIES` bodies."""
    h = design.link_length if link_length is None else link_length
    n = body_count(design, h)
    if n <= MAX_BODIES:
        return None
    cost = (f"at most {MAX_BODIES} bodies: a 1 ms step costs ~70 ms at 400 bodies and grows as "
            "bodies^3, and MuJoCo refuses chains deeper than ~1,020 bodies")
    stretches = elastic_stretches(design)
    if len(stretches) > MAX_BODIES:  # no link length helps: the magnets and segments cut it too finely
        key = "magnet" if len(design.magnets) >= len(design.segments) else "segment"
        return InputError(source, key, f"{cost}; {len(design.segments)} segments and {len(design.magnets)} "
                          f"magnets cut the tentacle into {len(stretches)} elastic stretches of >= 1 body "
                          "each", f"<{len(stretches)} stretches>")
    # the smallest link length that fits, by bisection (the count never grows with the link length;
    # at the tentacle's length every stretch is one body)
    lo, hi = h, max(design.total_length, h)
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if sum(_elements(b - a, mid) for a, b, _ in stretches) <= MAX_BODIES:
            hi = mid
        else:
            lo = mid
    digits = 10 ** (math.floor(math.log10(hi)) - 2)  # hi rounded up to 3 significant digits
    return InputError(source, key,
                      f"a link length >= {math.ceil(hi / digits) * digits:.3g} m ({cost}; this one makes {n})", h)


def check_body_count(design: Design, link_length: float | None = None, source: str | None = None,
                     key: str = "tentacle.link_length") -> None:
    """Raise `InputError` when `design` at `link_length` (default: its own) makes more than
    `MAX_BODIES` bodies.

    Args:
        design: The design.
        link_length: A link length overriding the design's [m] (a scenario's), or None.
        source: The file that sets the link length, for the message (default: the design's).
        key: Its dotted key there (a scenario's is ``"simulation.link_length"``).
    """
    error = _body_count_error(design, design.source if source is None else source, link_length, key)
    if error is not None:
        raise error

