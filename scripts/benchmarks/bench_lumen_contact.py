"""Wall contact of a capsule chain inside a lumen: cost and penetration of each wall method.

    python scripts/benchmarks/bench_lumen_contact.py [--methods sdf tube_sdf coacd]
        [--variants r1 r3] [--geometries straight curved ytree] [--duration 2.0] [--quick]

A chain of capsules (raw MjSpec: hinge pairs with springs and dampers, gravity, the ``discrete``
integrator, dt = 5 ms) starts straight on the floor of a lumen (half the contact margin off it) and
is driven against the wall:
gravity is sideways (-z, across every tube); the chain's base slides along the entrance axis on a
position servo (at most 0.1 N) that inserts it at 15 mm/s from t = 0.2 s (pushing it round the
bend, into a branch); in the last third a tip force ramped to 0.1 N over 0.2 s presses the tip down (-z). Variants:

  r1: 25 links of 2.0 mm, radius 1 mm, 0.28 g, hinge k = 4e-4 N m/rad (E = 1 MPa), lumen radius 2.5 mm
  r3: 20 links of 2.0 mm, radius 3 mm, 2.0 g,  hinge k = 3e-2 N m/rad,            lumen radius 5 mm

Lumens (tentacle_sim.anatomy.wall.tube_union_mesh: unions of cylinders and spheres, 48 segments a
circle): straight (one tube), curved (straight lead, a 90 degree arc of bend radius 6 lumen radii,
a 40 mm exit), ytree (a trunk and two 35 degree branches of 0.8 x its radius, Murray's law; the carina
rounded as wall.add_lumen_wall's tube_sdf rounds it, the sdf and coacd meshes are marching cubes of
that same lumen). Methods (wall.METHODS):
sdf (the reversed mesh as an octree SDF geom), tube_sdf (the exact tube-tree plugin), coacd (CoACD
hulls of the 2 mm wall shell; decompositions are cached in the user cache, the first run takes
minutes).

Per run it reports the mean CPU time of one mj_step [us] (process time, the median over --repeats
passes of the same trajectory: on a shared machine wall-clock time was 4-8 x larger and erratic),
per capsule [us], the real-time factor dt / step, the
largest penetration over time [mm] (how far the deepest point of a capsule's surface lies beyond the
analytic wall, see capsule_penetration; < 0 is the smallest clearance), the number of
capsule centres that left the lumen (leaks, summed over steps), the mean contacts a step, and the
tip's final insertion [mm] (how far the chain got).

Measured (MuJoCo 4.2.0, wall defaults, --repeats 2, on a shared 2-core machine; CPU time):

    variant lumen    method    step us  us/cap    RTF  pen mm leaks con/step insert mm build s
    ------------------------------------------------------------------------------------------
    r1      straight sdf          2781   111.2    1.8  -0.015     0    265.3      26.7     9.6
    r1      straight tube_sdf     2255    90.2    2.2  -0.011     0    189.0      26.7     0.1
    r1      straight coacd         566    22.6    8.8   0.501     0     92.5       1.9     0.2
    r1      curved   sdf          3287   131.5    1.5  25.265  1333    240.9      -4.0     8.8
    r1      curved   tube_sdf     2180    87.2    2.3   0.131     0    176.1      26.7     0.6
    r1      curved   coacd         886    35.4    5.6   0.608     0    258.2      -0.8   529.6
    r1      ytree    sdf          1855    74.2    2.7   0.201     0    178.7      26.7    11.4
    r1      ytree    tube_sdf     2214    88.6    2.3   0.276     0    192.0      26.7     0.2
    r1      ytree    coacd         253    10.1   19.8  45.786  8289     24.4       2.2     1.2
    r3      straight sdf          1020    51.0    4.9  -0.026     0    115.5      26.5     2.8
    r3      straight tube_sdf      808    40.4    6.2  -0.026     0    205.8      26.6     0.0
    r3      straight coacd         217    10.9   23.0   0.100     0     49.1       1.0     0.0
    r3      curved   sdf          1129    56.4    4.4   0.149     0    105.7       0.4     2.7
    r3      curved   tube_sdf     1132    56.6    4.4  -0.024     0    137.1      26.5     0.3
    r3      curved   coacd        1466    73.3    3.4   0.918     0    400.0      -0.1   789.5
    r3      ytree    sdf           966    48.3    5.2   0.542     0     60.1      26.4     6.6
    r3      ytree    tube_sdf     1469    73.5    3.4   2.523     0    125.3      15.3     0.1
    r3      ytree    coacd         270    13.5   18.5   0.041     0     19.8       1.0     0.5

Reading (the tube_sdf ytree rows are from the release with the conservative carina blend, --repeats
1; the other rows from the release before): tube_sdf (the default) kept every chain inside every
lumen (leaks 0) and within 0.2 mm of the wall except in the Y: r1, 0.28 mm in the last third, when
the 0.1 N tip force pressed the 11 mg tip link into a 2 mm branch (0.07 mm with 0.05 N: the depth
beyond the wall grows as force / link mass), and r3, 2.5 mm for a few steps, when the 3 mm links
snapped over the carina's nose at 0.4 m/s (2 mm in one 5 ms step); with --timestep 0.0025 (the wall's
time constant follows: twice the step) r1 ytree reaches 0.041 mm and r3 ytree stays 0.017 mm clear,
stopped at the carina, and every tube_sdf run stays within 0.041 mm (straight -0.014 / -0.026, curved
0.010 / -0.026 mm for r1 / r3). While only pushed the chains never touched the wall (-0.02 mm, inside the
0.05 mm contact margin). sdf matched it in straight tubes; its octree (depth 7, cells of bounding box / 128) lost contacts in
the long curved r1 lumen (25 mm, leaks) and let the r3 tip 0.54 mm into the Y. CoACD's hulls bulged
0.1-0.9 mm into the lumen, stopped the insertion at their seams (insert 1-2 mm) and let the r1 chain
out of the Y; they are the cheapest (10-35 us a capsule) and took up to 13 minutes to decompose
(build s of 0-1 s: from the user cache).
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    import trimesh

from tentacle_sim.anatomy.wall import (
    DEFAULT_FILLET_FRACTION,
    DEFAULT_MARGIN,
    METHODS,
    add_lumen_wall,
    tube_segments,
    tube_union_mesh,
)

DT = 0.005
MURRAY = 0.8
"""Branch / trunk radius of the ytree (Murray's law: 2^(-1/3) = 0.79)."""
FILLET_FRACTION = DEFAULT_FILLET_FRACTION
"""Junctions of the ytree are rounded as wall.add_lumen_wall rounds them: the same lumen for every method."""
INSERT_FORCE = 0.1
"""Largest push of the insertion servo [N] (a blocked chain is pressed with this, not more)."""


@dataclass(frozen=True)
class Variant:
    links: int
    link: float      # link length [m]
    radius: float    # capsule radius [m]
    mass: float      # chain mass [kg]
    k: float         # hinge stiffness [N m/rad]
    lumen: float     # lumen radius [m]


VARIANTS = {
    "r1": Variant(25, 2.0e-3, 1.0e-3, 0.28e-3, 4e-4, 2.5e-3),
    "r3": Variant(20, 2.0e-3, 3.0e-3, 2.0e-3, 3e-2, 5.0e-3),
}


def lumen_segments(geometry: str, v: Variant) -> np.ndarray:
    lead = v.links * v.link + 3 * v.lumen  # the chain starts straight inside the lead
    r = v.lumen
    if geometry == "straight":
        return tube_segments([[0, 0, 0], [lead + 40e-3, 0, 0]], r)
    if geometry == "curved":
        bend = 6 * r
        t = np.linspace(0, np.pi / 2, 25)
        arc = np.column_stack([lead + bend * np.sin(t), bend * (1 - np.cos(t)), 0 * t])
        return tube_segments(np.vstack([[0, 0, 0], arc, arc[-1] + [0, 40e-3, 0]]), r)
    if geometry == "ytree":
        j = np.array([lead, 0, 0])
        rows = [tube_segments([[0, 0, 0], j], r)]
        for s in (1, -1):
            a = np.deg2rad(35)
            rows.append(tube_segments([j, j + 40e-3 * np.array([np.cos(a), s * np.sin(a), 0])], MURRAY * r))
        return np.vstack(rows)
    raise ValueError(geometry)


def same_tube_pairs(rows: np.ndarray) -> np.ndarray:
    """(n, n) bool: segments i, j belong to one tube, a chain of segments joined end to end where
    only two meet (tube_sdf.c's rule: such pairs are never blended)."""
    n = len(rows)
    ends = np.concatenate([rows[:, :3], rows[:, 3:6]])  # a of every segment, then b
    same = np.abs(ends[:, None] - ends[None]).sum(-1) < 1e-9
    tube = np.arange(n)
    for u, w in zip(*np.nonzero(same & (same.sum(1) == 2)[:, None])):
        a, b = tube[u % n], tube[w % n]
        tube[tube == max(a, b)] = min(a, b)
    return tube[:, None] == tube[None]


def wall_phi(points: np.ndarray, rows: np.ndarray, fillet: float = 0.0) -> np.ndarray:
    """Analytic distance to the wall, positive inside the lumen: tube_sdf.c's phi (its conservative
    blend of the best segments of two tubes when `fillet` > 0, never above their max)."""
    a, b, ra, rb = rows[:, :3], rows[:, 3:6], rows[:, 6], rows[:, 7]
    ab = b - a
    ap = points[:, None, :] - a[None]
    t = np.clip((ap * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    d = np.linalg.norm(ap - t[..., None] * ab[None], axis=-1)
    phi = ra[None] + t * (rb - ra)[None] - d
    best = phi.argmax(axis=1)
    top = phi[np.arange(len(points)), best]
    if fillet <= 0 or len(rows) < 2:
        return top
    others = np.where(same_tube_pairs(rows)[best], -np.inf, phi)
    x = np.minimum((top - others.max(axis=1)) / fillet, 1.0)
    return top - fillet * (1 - x) ** 2 * (0.125 + 0.75 * x)


def _sphere_directions(n: int = 64) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    t = np.pi * (1 + 5 ** 0.5) * k
    return np.column_stack([np.sqrt(1 - z * z) * np.cos(t), np.sqrt(1 - z * z) * np.sin(t), z])


DIRECTIONS = _sphere_directions()


def capsule_penetration(centres, axes, radius: float, rows, fillet: float, *, along: int = 9,
                        refine: int = 12) -> np.ndarray:
    """How deep each capsule (centres (k, 3), half-axis vectors (k, 3)) lies beyond the wall [m]
    (< 0: its clearance): -min of wall_phi over the capsule's surface. wall_phi is exact outside
    the lumen, so the deepest point is measured exactly (inside the lumen it only bounds the
    distance from below, which is why axis points are not used). The surface is sampled (`along`
    spheres on the axis x 64 directions), then the deepest sample is refined by projected gradient
    descent on its sphere."""
    k = len(centres)
    s = np.linspace(-1, 1, along)
    axis_pts = centres[:, None, :] + s[None, :, None] * axes[:, None, :]  # k, along, 3
    pts = axis_pts[:, :, None, :] + radius * DIRECTIONS[None, None]  # k, along, 64, 3
    phi = wall_phi(pts.reshape(-1, 3), rows, fillet).reshape(k, along, -1)
    flat = phi.reshape(k, -1).argmin(axis=1)
    ia, iu = np.divmod(flat, len(DIRECTIONS))
    c = axis_pts[np.arange(k), ia]
    u = DIRECTIONS[iu].copy()
    best = phi.reshape(k, -1)[np.arange(k), flat]
    step, eps = 0.3, 1e-7
    for _ in range(refine):  # descend phi(c + r u) over unit u
        p = c + radius * u
        grad = np.stack([(wall_phi(p + eps * e, rows, fillet) - wall_phi(p - eps * e, rows, fillet)) / (2 * eps)
                         for e in np.eye(3)], axis=1)
        tangent = grad - (grad * u).sum(1, keepdims=True) * u
        trial = u - step * tangent
        trial /= np.linalg.norm(trial, axis=1, keepdims=True)
        value = wall_phi(c + radius * trial, rows, fillet)
        better = value < best
        u[better], best[better] = trial[better], value[better]
        step *= np.where(better.any(), 1.0, 0.5)
    return -best


def lumen_mesh(rows: np.ndarray, fillet: float) -> trimesh.Trimesh:
    """Closed outward mesh of the lumen: the union of tubes, or with `fillet` > 0 marching cubes of
    wall_phi (spacing an eighth of the smallest radius), so every method sees the same lumen."""
    ends = np.concatenate([rows[:, :3], rows[:, 3:6]])
    junction = (np.abs(ends[:, None] - ends[None]).sum(-1) < 1e-9).sum(1).max() > 2
    if fillet <= 0 or not junction:  # single tubes: nothing to round
        return tube_union_mesh(rows)
    import trimesh
    from skimage.measure import marching_cubes

    h = rows[:, 6:].min() / 8
    r = rows[:, 6:].max()
    lo = np.minimum(rows[:, :3], rows[:, 3:6]).min(0) - r - 3 * h
    hi = np.maximum(rows[:, :3], rows[:, 3:6]).max(0) + r + 3 * h
    axes = [np.arange(lo[k], hi[k] + h, h) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    phi = np.concatenate([wall_phi(chunk, rows, fillet) for chunk in np.array_split(grid, 1 + len(grid) // 200_000)])
    # a level just off 0: grid points exactly on the surface can make the surface non-manifold
    verts, faces, _, _ = marching_cubes(phi.reshape([len(x) for x in axes]), 1e-3 * h, spacing=(h, h, h))
    mesh = trimesh.Trimesh(verts + lo, faces, process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def build(method: str, geometry: str, v: Variant, timestep: float = DT, **wall_kw):
    """(model, segments, fillet, wall geom names)."""
    rows = lumen_segments(geometry, v)
    fillet = wall_kw.setdefault("fillet", FILLET_FRACTION * rows[:, 6:].min())
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.gravity = [0, 0, -9.81]
    mesh = None if method == "tube_sdf" else lumen_mesh(rows, fillet)
    walls = add_lumen_wall(spec, mesh, method=method, segments=rows, **wall_kw)
    rest = 0.5 * wall_kw.get("margin", DEFAULT_MARGIN)  # on the floor, inside the contact margin
    add_chain(spec, v, start=np.array([1.5 * v.lumen, 0, -(v.lumen - v.radius) + rest]))
    model = spec.compile()
    return model, rows, fillet, walls


def add_chain(spec: mujoco.MjSpec, v: Variant, start, *, slide: bool = True):
    """Chain along +x from `start`: a base on a slide joint (servo ``insert``), then `v.links`
    capsules on hinge pairs (y, z) with stiffness v.k and damping 0.05 s x v.k; contype 1,
    conaffinity 2 (the tentacle's bits)."""
    m = v.mass / v.links
    base = spec.worldbody.add_body(name="base", pos=list(start))
    if slide:
        base.add_joint(name="insert", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        base.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.5 * v.radius, 0, 0], mass=m,
                      contype=0, conaffinity=0)
        act = spec.add_actuator(name="insert", target="insert", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        kp, kv = 200.0, 2.0
        act.gainprm[0] = kp
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[:3] = [0, -kp, -kv]
        act.forcelimited = True
        act.forcerange = [-INSERT_FORCE, INSERT_FORCE]
    parent = base
    for i in range(v.links):
        body = parent.add_body(name=f"link{i}", pos=[0 if i == 0 else v.link, 0, 0])
        for axis, tag in (([0, 1, 0], "y"), ([0, 0, 1], "z")):
            body.add_joint(name=f"j{tag}{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, stiffness=v.k,
                           damping=0.05 * v.k)
        body.add_geom(name=f"cap{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, v.link, 0, 0],
                      size=[v.radius, 0, 0], mass=m, contype=1, conaffinity=2)
        parent = body
    parent.add_site(name="tip", pos=[v.link, 0, 0])


def run(model, rows, fillet, v: Variant, duration: float, speed: float = 15e-3, tip_force: float = 0.1,
        measure: bool = True):
    """One trajectory; returns (mj_step CPU seconds a step, stats dict; without `measure` only the
    contact count)."""
    data = mujoco.MjData(model)
    caps = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"cap{i}") for i in range(v.links)])
    tip_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"link{v.links - 1}")
    dt = model.opt.timestep
    steps = round(duration / dt)
    spent, pen_max, leaks, ncon = 0.0, -np.inf, 0, 0
    for n in range(steps):
        t = n * dt
        data.ctrl[0] = speed * max(0.0, t - 0.2)
        ramp = min(1.0, max(0.0, (n - 2 * steps // 3) * dt / 0.2))  # over 0.2 s
        data.xfrc_applied[tip_body, :3] = [0, 0, -ramp * tip_force]
        t0 = time.process_time()
        mujoco.mj_step(model, data)
        spent += time.process_time() - t0
        ncon += data.ncon
        if not np.isfinite(data.qpos).all():
            return spent / (n + 1), {"pen": np.inf, "leaks": -1, "ncon": ncon / (n + 1), "insert": np.nan}
        if not measure:
            continue
        centre = data.geom_xpos[caps]
        axis = data.geom_xmat[caps].reshape(-1, 3, 3)[:, :, 2] * model.geom_size[caps, 1][:, None]
        pen_max = max(pen_max, float(capsule_penetration(centre, axis, v.radius, rows, fillet).max()))
        leaks += int((wall_phi(centre, rows, fillet) < 0).sum())
    tip = data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")]
    return spent / steps, {"pen": pen_max, "leaks": leaks, "ncon": ncon / steps, "insert": float(data.qpos[0]),
                           "tip": tip.copy()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--geometries", nargs="+", default=["straight", "curved", "ytree"],
                        choices=["straight", "curved", "ytree"])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds a run [s]")
    parser.add_argument("--repeats", type=int, default=3, help="timing passes a run (median)")
    parser.add_argument("--quick", action="store_true", help="0.6 s runs, one timing pass")
    parser.add_argument("--timeconst", type=float, help="solref time constant [s] (default wall's)")
    parser.add_argument("--solimp", type=float, nargs=5, help="solimp (default wall's)")
    parser.add_argument("--margin", type=float, help="contact margin [m] (default wall's)")
    parser.add_argument("--octree-depth", type=int, help="sdf method: octree depth (default wall's)")
    parser.add_argument("--pad", type=float, help="tube_sdf: marching-cubes box padding [m]")
    parser.add_argument("--tip-force", type=float, default=0.1, help="tip force of the last third [N]")
    parser.add_argument("--timestep", type=float, default=DT, help=f"time step [s] (default {DT})")
    args = parser.parse_args(argv)
    if args.quick:
        args.duration, args.repeats = 0.6, 1
    kw = {k: getattr(args, a) for k, a in (("timeconst", "timeconst"), ("solimp", "solimp"), ("margin", "margin"),
                                           ("octree_depth", "octree_depth"), ("thickness", "pad"))
          if getattr(args, a) is not None}
    header = (f"{'variant':7} {'lumen':8} {'method':8} {'step us':>8} {'us/cap':>7} {'RTF':>6} {'pen mm':>7} "
              f"{'leaks':>5} {'con/step':>8} {'insert mm':>9} {'build s':>7}")
    print(header)
    print("-" * len(header))
    for vname in args.variants:
        v = VARIANTS[vname]
        for geometry in args.geometries:
            for method in args.methods:
                t0 = time.perf_counter()
                model, rows, fillet, _ = build(method, geometry, v, args.timestep, **kw)
                built = time.perf_counter() - t0
                times, stats = [], {}
                for k in range(args.repeats):
                    per_step, out = run(model, rows, fillet, v, args.duration, tip_force=args.tip_force,
                                        measure=k == 0)
                    times.append(per_step)
                    stats = stats or out
                step = statistics.median(times)
                print(f"{vname:7} {geometry:8} {method:8} {step * 1e6:8.0f} {step * 1e6 / v.links:7.1f} "
                      f"{args.timestep / step:6.1f} {stats['pen'] * 1e3:7.3f} {stats['leaks']:5d} {stats['ncon']:8.1f} "
                      f"{stats['insert'] * 1e3:9.1f} {built:7.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
