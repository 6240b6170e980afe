"""Accuracy and cost of `extract_centreline` on meshes of known centreline, at a few pitches.

    python scripts/studies/centreline_extraction.py [--per-radius 4 6 8] [--segments 64]

Cases (the same as tests/test_anatomy_skeleton.py's): a curved tube (4 mm radius, 30 mm straight then
a 90 deg arc of 40 mm radius, flat caps; circles of `--segments` facets) and a Y (parent 5 mm radius x
30 mm up +z, a ball at the fork, children 3.5 mm x 30 mm at +-35 deg). Deviations are distances from
the extracted points to the true centreline, over the points more than one local radius from a cap
(and, for the Y, more than one parent radius from the fork, where a medial axis leaves the tubes'
axes); the radius error is the largest |radius / nominal - 1| over those points; the length error
compares the summed branch lengths with the true ones (for the Y it includes the fork's offset).
About 10 s on a 2-core machine, with or without embreex (identical numbers from both ray engines).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from tentacle_sim.anatomy.skeleton import extract_centreline

from tentacle_sim.testing.shapes import RADIUS, TUBE_LENGTH, Y_CHILD, Y_PARENT, tube_distance, tube_mesh, y_mesh


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance [m] from (n, 3) `points` [m] to segment a-b, and the nearest point's distance [m] from a."""
    axis = b - a
    t = np.clip((points - a) @ axis / (axis @ axis), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * axis), axis=1), t * np.linalg.norm(axis)


def _length(branches: list) -> float:
    """Summed length [m] of the branches' polylines."""
    return float(sum(np.linalg.norm(np.diff(b.points, axis=0), axis=1).sum() for b in branches))


def tube_row(per_radius: float, segments: int) -> tuple:
    """(pitch, branches, max and mean dev, radius and length error, time) on the curved tube."""
    mesh, pitch = tube_mesh(segments=segments), RADIUS / per_radius
    start = time.perf_counter()
    branches = extract_centreline(mesh, pitch=pitch, root_hint=np.zeros(3))
    seconds = time.perf_counter() - start
    points, radii = np.vstack([b.points for b in branches]), np.concatenate([b.radii for b in branches])
    distance, s = tube_distance(points)
    inner = (s > RADIUS) & (s < TUBE_LENGTH - RADIUS)
    return (pitch, len(branches), distance[inner].max(), distance[inner].mean(),
            np.abs(radii[inner] / RADIUS - 1).max(), _length(branches) / TUBE_LENGTH - 1, seconds)


def y_row(per_radius: float) -> tuple:
    """(pitch, branches, max and mean dev, radius and length error, time) on the Y; pitch from the child."""
    mesh, fork, directions = y_mesh()
    pitch = Y_CHILD[0] / per_radius
    start = time.perf_counter()
    branches = extract_centreline(mesh, pitch=pitch)
    seconds = time.perf_counter() - start
    tubes = [(np.zeros(3), Y_PARENT)] + [(fork + Y_CHILD[1] * u, Y_CHILD) for u in directions]  # (cap, size)
    points, radii = np.vstack([b.points for b in branches]), np.concatenate([b.radii for b in branches])
    found = [_segment_distance(points, fork, cap) for cap, _ in tubes]
    nearest = np.argmin([d for d, _ in found], axis=0)
    distance, from_fork = np.choose(nearest, [d for d, _ in found]), np.choose(nearest, [t for _, t in found])
    radius_of, length_of = np.array([size for _, size in tubes]).T
    inner = ((from_fork < length_of[nearest] - radius_of[nearest])
             & (np.linalg.norm(points - fork, axis=1) > Y_PARENT[0]))
    radius_error = np.abs(radii[inner] / radius_of[nearest][inner] - 1).max()
    return (pitch, len(branches), distance[inner].max(), distance[inner].mean(), radius_error,
            _length(branches) / length_of.sum() - 1, seconds)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--per-radius", type=float, nargs="+", default=[4.0, 6.0, 8.0],
                        help="voxels per (smallest) radius: pitch = radius / this (default 4 6 8)")
    parser.add_argument("--segments", type=int, default=64, help="facets around the curved tube (default 64)")
    args = parser.parse_args(argv)
    print(f"{'case':>5} {'r/pitch':>7} {'pitch':>6} {'branches':>8} {'max dev':>8} {'':>6} {'mean dev':>8} "
          f"{'':>6} {'radius err':>10} {'length err':>10} {'time':>6}")
    print(f"{'':>5} {'':>7} {'[mm]':>6} {'':>8} {'[mm]':>8} {'[% r]':>6} {'[mm]':>8} {'[% r]':>6} "
          f"{'[%]':>10} {'[%]':>10} {'[s]':>6}")
    cases = [("tube", RADIUS, lambda k: tube_row(k, args.segments)), ("Y", Y_CHILD[0], y_row)]
    for case, radius, row in cases:
        for k in args.per_radius:
            pitch, count, worst, mean, radius_error, length_error, seconds = row(k)
            print(f"{case:>5} {k:7.1f} {pitch * 1e3:6.3f} {count:8d} {worst * 1e3:8.4f} "
                  f"{100 * worst / radius:6.2f} {mean * 1e3:8.4f} {100 * mean / radius:6.2f} "
                  f"{100 * radius_error:10.2f} {100 * length_error:10.3f} {seconds:6.2f}")
    print(f"(% r: of the tube's radius, or the Y child's {Y_CHILD[0] * 1e3:.1f} mm; a {args.segments}-facet "
          f"tube's inscribed radius is {100 * (1 - math.cos(math.pi / args.segments)):.2f} % below nominal)")


if __name__ == "__main__":
    main()
