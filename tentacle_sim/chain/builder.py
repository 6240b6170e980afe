"""Design -> `mujoco.MjSpec` -> `MjModel`: a chain of rigid links with elastic hinge joints.

Discretization. Every elastic interval (the tentacle minus the magnets, split at segment
boundaries) of length L is cut into n = round(L / link_length) elements of length h = L/n. Each
element's compliance is lumped into one joint at its midpoint: two bending hinges (about d1, d2,
k = EI/h) and one twist hinge (about d3, k = GJ/h). So the compliances between the clamp and a
magnet add up to exactly L/EI and L/GJ (a tip-moment cantilever is exact at any n), and the
half-elements at the clamp and at each magnet face belong to the clamp or to the rigid magnet body.
A magnet flush with the clamp (or with another magnet that is) has no elastomer between it and the
clamp: it is part of the clamp (or of the insertion carriage), never moves, and is in no body.

Damping is stiffness-proportional, c = damping_time * k: every quasi-static mode relaxes on the
same time scale and the equilibria are untouched.

Fewer twist hinges (`links_per_twist` > 1) is the cheaper chain for many links: the step's cost is
the factorization of the dense n_dof x n_dof mass matrix of a serial chain (~n_dof^3), and one twist
hinge per k links, carrying the series compliance of the k it replaces, takes n_dof from 3n to
about (2 + 1/k) n (docs/performance.md). The compliance between the clamp and each magnet stays
exact, so tip-couple bend and twist and planar loads are unchanged; only where a twist happens
along a 3D-bent stretch moves, by up to k/2 links.
"""

from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass
from typing import Callable, Sequence

import mujoco
import numpy as np

from tentacle_sim.chain import model_cache
from tentacle_sim.chain.collision import TENTACLE_CONAFFINITY, TENTACLE_CONTYPE
from tentacle_sim.constants import MU0, STANDARD_GRAVITY
from tentacle_sim.design.discretization import check_body_count, elastic_stretches
from tentacle_sim.design.model import Design
from tentacle_sim.errors import InputError
from tentacle_sim.design.stiffness import segment_stiffness

__all__ = ["BodyLayout", "ChainLayout", "Chain", "chain_layout", "build_spec", "build_chain", "CLAMP",
           "MIN_BODY_MASS", "MAX_LINKS_PER_TWIST", "twist_hinges", "STATIC_TREE_BODIES", "MIN_STATIC_SPLIT",
           "STATIC_TREES", "static_trees", "tree_starts", "tree_base_name", "forward_kinematics",
           "build_static_chain"]


CLAMP = -1
"""`ChainLayout.magnet_bodies` entry of a magnet carried by the clamp (or the insertion carriage)."""

MAX_LINKS_PER_TWIST = 1000
"""Largest `links_per_twist` accepted (more than any chain has bodies: one twist hinge a stretch)."""

MIN_BODY_MASS = 1e-14
"""Least mass [kg] and principal inertia [kg m^2] a body gets in the MuJoCo model.

MuJoCo refuses moving bodies under 1e-15 (mjMINVAL); a thin link reaches that already (a 0.3 mm
elastomer link 1 mm long has I_zz ~ 9e-16 kg m^2). Raising the inertia only slows the transients
of such bodies (the statics do not use it); raising the mass changes gravity by < 1e-13 N a body.
"""


@dataclass(frozen=True)
class BodyLayout:
    """One rigid body of the chain in the straight rest configuration.

    Attributes:
        name: MuJoCo body name.
        start: Arc length of its proximal end (its joint) [m].
        end: Arc length of its distal end [m].
        mass: [kg].
        com: Centre of mass on the local z axis [m] (from `start`).
        inertia: Principal moments about the COM (x, y, z) [kg m^2].
        moment: Magnetic dipole moment in the local rest frame [A m^2], shape (3,).
        radius: Section radius (for drawing and contact) [m].
        stiffness: Joint stiffness (bend d1, bend d2, twist d3) at `start` [N m/rad].
        magnets: Indices into `Design.magnets` of the magnets it carries.
    """

    name: str
    start: float
    end: float
    mass: float
    com: float
    inertia: np.ndarray
    moment: np.ndarray
    radius: float
    stiffness: np.ndarray
    magnets: tuple[int, ...]

    @property
    def length(self) -> float:
        return self.end - self.start


@dataclass(frozen=True)
class ChainLayout:
    """The discretized tentacle.

    Attributes:
        bodies: Movable bodies, clamp outwards.
        fixed_length: Arc length rigidly held by the clamp [m] (half the first element).
        magnet_bodies: For each magnet, the index of the body that carries it, or `CLAMP` (-1) for
            a magnet flush with the clamp: it is part of the clamp (or the insertion carriage),
            does not move relative to it and adds no moment or mass to any body.
    """

    bodies: tuple[BodyLayout, ...]
    fixed_length: float
    magnet_bodies: tuple[int, ...]

    @property
    def clamp_magnets(self) -> tuple[int, ...]:
        """Indices into `Design.magnets` of the magnets the clamp carries."""
        return tuple(i for i, b in enumerate(self.magnet_bodies) if b == CLAMP)




class _MassSum:
    """Accumulates cylinders and shells on the local z axis into mass, COM and inertia."""

    def __init__(self, origin: float):
        self.origin = origin
        self.parts: list[tuple[float, float, float, float]] = []  # mass, centre z, Ixx_c, Izz_c

    def add(self, density: float, r_out: float, r_in: float, a: float, b: float) -> None:
        length = b - a
        if length <= 0:
            return
        mass = density * math.pi * (r_out**2 - r_in**2) * length
        rr = r_out**2 + r_in**2
        self.parts.append((mass, 0.5 * (a + b) - self.origin, mass * (3 * rr + length**2) / 12, mass * rr / 2))

    def totals(self) -> tuple[float, float, np.ndarray]:
        mass = sum(p[0] for p in self.parts)
        com = sum(p[0] * p[1] for p in self.parts) / mass
        ixx = sum(p[2] + p[0] * (p[1] - com) ** 2 for p in self.parts)
        izz = sum(p[3] for p in self.parts)
        return mass, com, np.array([ixx, ixx, izz])


def chain_layout(design: Design) -> ChainLayout:
    """Discretize `design` into rigid bodies and joints (pure; no MuJoCo).

    Raises:
        InputError: the design (or a link length it was given after parsing) makes more than
            `tentacle_sim.design.limits.MAX_BODIES` bodies, or its magnets leave nothing elastic.
    """
    check_body_count(design)
    stretches = elastic_stretches(design)  # (start, end, segment index) of every stretch with no magnet
    if not stretches:
        raise InputError(design.source, "magnet", "magnets that leave some of the tentacle elastic",
                         "<magnets covering all of it>")
    stiff = [segment_stiffness(s, design.source) for s in design.segments]
    joints: list[tuple[float, np.ndarray]] = []  # (arc length, stiffness triple)
    for a, b, seg in stretches:
        n = max(1, round((b - a) / design.link_length))
        h = (b - a) / n
        ei1, ei2 = stiff[seg].bending
        k = np.array([ei1 / h, ei2 / h, stiff[seg].GJ / h])
        joints += [(a + (e + 0.5) * h, k) for e in range(n)]
    joints.sort(key=lambda j: j[0])
    ends = [j[0] for j in joints[1:]] + [design.total_length]
    bodies = []
    magnet_bodies = [CLAMP] * len(design.magnets)  # a magnet before the first joint stays CLAMP
    for i, ((s0, k), s1) in enumerate(zip(joints, ends)):
        mass = _MassSum(s0)
        moment = np.zeros(3)
        carried = tuple(mi for mi, m in enumerate(design.magnets) if s0 <= m.position < s1)
        for seg in design.segments:
            a, b = max(s0, seg.start), min(s1, seg.end)
            if b <= a:
                continue
            r = seg.diameter / 2
            # cut the magnets' spans out of this piece of elastomer
            pieces, cursor = [], a
            for m in design.magnets:
                ma, mb = max(m.start, a), min(m.end, b)
                if mb <= ma:
                    continue
                pieces.append((cursor, ma, 0.0))
                pieces.append((ma, mb, m.diameter / 2))
                cursor = mb
            pieces.append((cursor, b, 0.0))
            for pa, pb, r_in in pieces:
                mass.add(seg.elastomer.density, r, r_in, pa, pb)
                if seg.magnetization is not None and pb > pa:
                    volume = math.pi * (r**2 - r_in**2) * (pb - pa)
                    moment += seg.magnetization.remanence / MU0 * volume * seg.magnetization.direction
        for mi in carried:
            m = design.magnets[mi]
            mass.add(m.density, m.diameter / 2, 0.0, m.start, m.end)
            moment += m.remanence / MU0 * m.volume * m.direction
            magnet_bodies[mi] = i
        total_mass, com, inertia = mass.totals()
        radius = design.segment_at(0.5 * (s0 + s1)).diameter / 2
        bodies.append(BodyLayout(f"link_{i}", s0, s1, total_mass, com, inertia, moment, radius, k, carried))
    return ChainLayout(tuple(bodies), joints[0][0], tuple(magnet_bodies))


@dataclass(frozen=True)
class Chain:
    """A compiled tentacle.

    Attributes:
        design: The design it came from.
        layout: Its discretization.
        model: The compiled model.
        body_ids: MuJoCo body id of each layout body, shape (nbody,).
        dof_body: Layout body index of each hinge dof, shape (nv_hinge,).
        hinge_dofs: dof addresses of the hinges, in chain order, shape (nv_hinge,).
        hinge_qpos: qpos addresses of the hinges, shape (nv_hinge,).
        stiffness: Hinge stiffness [N m/rad], shape (nv_hinge,).
        moments_local: Dipole moment of each body in its local frame [A m^2], shape (nbody, 3).
        carriage_mocap: mocap index of the insertion carriage, or -1 without an introducer.
        links_per_twist: Links per twist hinge it was built with (see `twist_hinges`).
        tree_bases: For a chain built in several kinematic trees (`kinematic_trees`), one row per
            tree after the first: (mocap index of its base, MuJoCo id of the body whose frame the
            base takes), in chain order; shape (trees - 1, 2), empty for the one serial tree.
            `forward_kinematics` follows them; such a chain is for quasi-static solves only.
    """

    design: Design
    layout: ChainLayout
    model: mujoco.MjModel
    body_ids: np.ndarray
    dof_body: np.ndarray
    hinge_dofs: np.ndarray
    hinge_qpos: np.ndarray
    stiffness: np.ndarray
    moments_local: np.ndarray
    carriage_mocap: int = -1
    links_per_twist: int = 1
    tree_bases: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2), dtype=int))

    @property
    def root_body_id(self) -> int:
        """MuJoCo body id of the chain's root: the clamp, or the insertion carriage."""
        return int(self.model.body("carriage" if self.carriage_mocap >= 0 else "clamp").id)

    @property
    def magnet_body_ids(self) -> np.ndarray:
        """MuJoCo body id of each magnet's body (`root_body_id` for a magnet the clamp carries)."""
        root = self.root_body_id
        return np.array([self.body_ids[b] if b != CLAMP else root for b in self.layout.magnet_bodies],
                        dtype=int)

    def magnet_offsets(self) -> np.ndarray:
        """Centre of each magnet in its body's frame [m], shape (nmagnet, 3).

        A magnet the clamp carries is given in the root's frame (`root_body_id`), which sits at arc
        length 0 of the tentacle.
        """
        out = np.zeros((len(self.design.magnets), 3))
        for i, m in enumerate(self.design.magnets):
            b = self.layout.magnet_bodies[i]
            out[i, 2] = m.position - (self.layout.bodies[b].start if b != CLAMP else 0.0)
        return out

    def to_xml(self) -> str:
        """The MJCF of this chain, for inspection (as one serial tree, whatever `kinematic_trees` it
        was built with: the model to simulate)."""
        return build_spec(self.design, self.layout, insertion=self.carriage_mocap >= 0,
                          links_per_twist=self.links_per_twist).to_xml()


def twist_hinges(layout: ChainLayout, links_per_twist: int = 1) -> dict[int, float]:
    """Bodies that carry a twist hinge, and its stiffness [N m/rad] (pure; no MuJoCo).

    Consecutive bodies are grouped `links_per_twist` at a time, never across a magnet (a group ends
    at a body that carries one), so the twist compliance between the clamp and every magnet is
    the exact sum. Each group's middle body gets the hinge, with the group's series stiffness
    1 / sum(1 / k_i). With `links_per_twist` = 1 every body keeps its own.

    Raises:
        ValueError: `links_per_twist` is not an integer in [1, `MAX_LINKS_PER_TWIST`].
    """
    if isinstance(links_per_twist, bool) or not isinstance(links_per_twist, (int, np.integer)) \
            or not 1 <= links_per_twist <= MAX_LINKS_PER_TWIST:
        raise ValueError(f"links_per_twist must be an integer in [1, {MAX_LINKS_PER_TWIST}], "
                         f"got {links_per_twist!r}")
    groups, current = [], []
    for i, body in enumerate(layout.bodies):
        current.append(i)
        if len(current) == links_per_twist or body.magnets:
            groups.append(current)
            current = []
    if current:
        groups.append(current)
    return {g[len(g) // 2]: 1.0 / sum(1.0 / layout.bodies[i].stiffness[2] for i in g) for g in groups}


STATIC_TREE_BODIES = 40
"""Bodies per kinematic tree of a chain built for quasi-static solves (`build_static_chain`)."""

MIN_STATIC_SPLIT = 60
"""Fewest bodies a quasi-static chain is split at (below it, one serial tree compiles in ~15 ms)."""

STATIC_TREES = "static"
"""`build_chain`'s ``kinematic_trees`` for `static_trees` of the chain's body count."""


def static_trees(nbody: int) -> int:
    """Kinematic trees of a quasi-static chain of `nbody` bodies: one below `MIN_STATIC_SPLIT`, else
    one per `STATIC_TREE_BODIES` bodies (pure)."""
    return 1 if nbody < MIN_STATIC_SPLIT else -(-nbody // STATIC_TREE_BODIES)


def tree_starts(nbody: int, trees: int) -> list[int]:
    """Layout indices of the first body of each kinematic tree after the first, in chain order:
    `trees` pieces as equal as the body count allows (pure).

    Raises:
        ValueError: `trees` is not an integer >= 1.
    """
    if isinstance(trees, bool) or not isinstance(trees, (int, np.integer)) or trees < 1:
        raise ValueError(f"kinematic_trees must be an integer >= 1, got {trees!r}")
    trees = min(int(trees), max(nbody, 1))
    return sorted({round(t * nbody / trees) for t in range(1, trees)} - {0})


def tree_base_name(tree: int) -> str:
    """Name of the mocap base of kinematic tree `tree` (1 for the second tree, ...)."""
    return f"tree{tree}_base"


def build_spec(design: Design, layout: ChainLayout | None = None, *, timestep: float = 1e-3,
               gravity: bool = True, insertion: bool = False, links_per_twist: int = 1,
               kinematic_trees: int = 1) -> mujoco.MjSpec:
    """The MuJoCo spec of `design`.

    Args:
        design: The tentacle.
        layout: Its discretization (computed when None).
        timestep: Integration step [s].
        gravity: Whether gravity (`constants.STANDARD_GRAVITY` along world -z) acts.
        insertion: Hang the chain from a kinematic carriage that slides along the clamp axis, so
            the tentacle can be pushed out of an introducer (see `tentacle_sim.chain.insertion`).
        links_per_twist: One twist hinge per this many links (see `twist_hinges`); 1, the
            default, gives every link its own.
        kinematic_trees: Build the chain as this many serial trees (`tree_starts`), each after the
            first hanging from a mocap base ``tree<t>_base`` that `forward_kinematics` puts at the
            frame of the body before it: the same kinematics, for the quasi-static solvers only (a
            mocap base passes no force). MuJoCo's compile costs about bodies x dofs^2 per tree
            (`mj_setConst` solves the dense mass matrix of a serial tree for every body and dof): at
            160 links, five trees are built in 33-60 ms against 160-257 ms for one
            (``scripts/benchmarks/bench_speed.py``). 1, the default, is the one serial chain that is
            simulated.

    Raises:
        ValueError: a bad `links_per_twist` or `kinematic_trees`.
    """
    layout = layout or chain_layout(design)
    tree_of = {j: t for t, j in enumerate(tree_starts(len(layout.bodies), kinematic_trees), start=1)}
    twists = twist_hinges(layout, links_per_twist)
    spec = mujoco.MjSpec()
    spec.modelname = design.name
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, -STANDARD_GRAVITY if gravity else 0.0]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.stat.extent = max(design.total_length, 0.01)
    spec.stat.center = design.base_position
    world = spec.worldbody
    world.add_light(pos=[0, 0, 0.2], dir=[0, 0, -1])
    clamp = world.add_body(name="clamp", pos=design.base_position, quat=design.base_quaternion)
    r0 = layout.bodies[0].radius
    clamp.add_geom(name="clamp_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=[1.6 * r0, 1.6 * r0, 0.5 * r0],
                   pos=[0, 0, -0.5 * r0], contype=0, conaffinity=0, rgba=[0.5, 0.5, 0.55, 1])
    parent, parent_start = clamp, 0.0
    if insertion:
        # a kinematic (mocap) carriage pushes the tentacle along the introducer; see `insertion`
        parent = world.add_body(name="carriage", pos=design.base_position, quat=design.base_quaternion,
                                mocap=True)
        clamp.add_geom(name="introducer_geom", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[1.25 * r0, design.total_length / 2, 0], pos=[0, 0, -design.total_length / 2],
                       contype=0, conaffinity=0, rgba=[0.6, 0.6, 0.7, 0.25])
    if layout.fixed_length > 0:
        parent.add_geom(name="clamped_geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r0, 0, 0],
                        fromto=[0, 0, 0, 0, 0, layout.fixed_length], contype=0, conaffinity=0,
                        rgba=[0.3, 0.75, 0.4, 1])
    for mi in layout.clamp_magnets:  # flush with the clamp: carried by the root, never moves
        _add_magnet(parent, design.magnets[mi], 0.0)
    base_rot = np.zeros(9)
    mujoco.mju_quat2Mat(base_rot, np.asarray(design.base_quaternion, dtype=float))
    for i, body in enumerate(layout.bodies):
        if i in tree_of:  # a new tree: its base stands where body i - 1's frame is (at rest, here)
            rest = np.asarray(design.base_position, dtype=float) + parent_start * base_rot.reshape(3, 3)[:, 2]
            parent = world.add_body(name=tree_base_name(tree_of[i]), pos=rest, quat=design.base_quaternion,
                                    mocap=True)
        b = parent.add_body(name=body.name, pos=[0, 0, body.start - parent_start])
        b.explicitinertial = True
        b.mass = max(body.mass, MIN_BODY_MASS)
        b.ipos = [0, 0, body.com]
        b.inertia = np.maximum(body.inertia, MIN_BODY_MASS)
        stiffness = (body.stiffness[0], body.stiffness[1], twists.get(i))
        for axis, name, k in zip(np.eye(3), ("bend1", "bend2", "twist"), stiffness):
            if k is None:  # this link's twist is lumped into a neighbour's hinge
                continue
            j = b.add_joint(name=f"{body.name}_{name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis)
            j.stiffness = [k, 0.0, 0.0]
            j.damping = [design.damping_time * k, 0.0, 0.0]
        b.add_geom(name=f"{body.name}_geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[body.radius, 0, 0],
                   fromto=[0, 0, 0, 0, 0, body.length], contype=TENTACLE_CONTYPE,
                   conaffinity=TENTACLE_CONAFFINITY, rgba=[0.3, 0.75, 0.4, 0.6])
        for mi in body.magnets:
            _add_magnet(b, design.magnets[mi], body.start)
        parent, parent_start = b, body.start
    parent.add_site(name="tip", pos=[0, 0, design.total_length - parent_start])
    return spec


def _add_magnet(body: mujoco.MjsBody, m, start: float) -> None:
    """The magnet's cylinder and its site (its name) on `body`, whose frame is at arc `start`."""
    body.add_geom(name=f"{m.name}_geom", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[m.diameter / 2, m.length / 2, 0], pos=[0, 0, m.position - start],
                  contype=0, conaffinity=0, rgba=[0.8, 0.2, 0.2, 1])
    body.add_site(name=m.name, pos=[0, 0, m.position - start])


def _model_size(layout: ChainLayout, links_per_twist: int, insertion: bool, bases: int = 0) -> tuple[int, int]:
    """(bodies, dofs) of the compiled chain: the world, the clamp, the carriage, one body a link, the
    trees' `bases`; two bending hinges a link and the twist hinges (`twist_hinges`)."""
    return (2 + int(insertion) + len(layout.bodies) + bases,
            2 * len(layout.bodies) + len(twist_hinges(layout, links_per_twist)))


def forward_kinematics(chain: Chain, data: mujoco.MjData) -> None:
    """``mj_kinematics`` of `chain` at ``data.qpos``; a chain in several trees (`Chain.tree_bases`)
    takes one pass per tree, each putting the next tree's base at the frame it hangs from."""
    mujoco.mj_kinematics(chain.model, data)
    for mocap, upstream in chain.tree_bases:
        data.mocap_pos[mocap] = data.xpos[upstream]
        data.mocap_quat[mocap] = data.xquat[upstream]
        mujoco.mj_kinematics(chain.model, data)


def build_static_chain(design: Design, *, timestep: float = 1e-3, gravity: bool = True) -> Chain:
    """`build_chain` for the quasi-static solvers: a long chain in `static_trees` kinematic trees
    (`build_spec`'s `kinematic_trees`), which compiles in a fraction of the time; never stepped."""
    return build_chain(design, timestep=timestep, gravity=gravity, kinematic_trees=STATIC_TREES)



def build_chain(design: Design, *, timestep: float = 1e-3, gravity: bool = True,
                insertion: bool = False, spec_edits: Sequence[Callable[[mujoco.MjSpec], None]] = (),
                links_per_twist: int = 1, kinematic_trees: int | str = 1) -> Chain:
    """Compile `design` into a `Chain`.

    Args:
        design: The tentacle.
        timestep: Integration step [s].
        gravity: Whether gravity acts.
        insertion: Hang the chain from an insertion carriage (see `build_spec`).
        spec_edits: Callables that edit the spec before it is compiled, in order (the world
            around the tentacle: `tentacle_sim.chain.obstacles.ObstacleEdit`, for example).
        links_per_twist: One twist hinge per this many links (see `twist_hinges`).
        kinematic_trees: As `build_spec`'s, or `STATIC_TREES` for `static_trees` of the layout.

    A chain of `model_cache.MIN_DOFS` dofs or more built without `spec_edits` is compiled once and
    then loaded from its MJB file (`tentacle_sim.chain.model_cache`): the same model, byte for byte.

    Raises:
        ValueError: a bad `links_per_twist`.
    """
    layout = chain_layout(design)
    if kinematic_trees == STATIC_TREES:
        kinematic_trees = static_trees(len(layout.bodies))
    starts = tree_starts(len(layout.bodies), kinematic_trees)
    model, key = None, None
    nbody, nv = _model_size(layout, links_per_twist, insertion, len(starts))
    if not spec_edits and nv >= model_cache.MIN_DOFS:  # a long chain: its compile is ~n_dof^3
        key = model_cache.model_key(design, layout, (timestep, gravity, insertion, links_per_twist, len(starts),
                                                     TENTACLE_CONTYPE, TENTACLE_CONAFFINITY,
                                                     STANDARD_GRAVITY, MIN_BODY_MASS),
                                      model_cache.source_of(__file__))
        model = model_cache.load(key, nbody, nv)
    if model is None:
        spec = build_spec(design, layout, timestep=timestep, gravity=gravity, insertion=insertion,
                          links_per_twist=links_per_twist, kinematic_trees=kinematic_trees)
        for edit in spec_edits:
            edit(spec)
        model = spec.compile()
        if key is not None:
            model_cache.store(key, model)
    body_ids = np.array([model.body(b.name).id for b in layout.bodies])
    dofs, qpos, dof_body, stiffness = [], [], [], []
    for i, b in enumerate(layout.bodies):
        for name in ("bend1", "bend2", "twist"):
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{b.name}_{name}") < 0:
                continue  # a lumped twist (links_per_twist > 1)
            jid = model.joint(f"{b.name}_{name}").id
            dofs.append(model.jnt_dofadr[jid])
            qpos.append(model.jnt_qposadr[jid])
            dof_body.append(i)
            stiffness.append(model.jnt_stiffness[jid])
    carriage = model.body("carriage").mocapid[0] if insertion else -1
    moments = np.array([b.moment for b in layout.bodies])
    bases = np.array([[model.body(tree_base_name(t)).mocapid[0], body_ids[j - 1]]
                      for t, j in enumerate(starts, start=1)], dtype=int).reshape(-1, 2)
    return Chain(design, layout, model, body_ids, np.array(dof_body), np.array(dofs), np.array(qpos),
                 np.array(stiffness), moments, int(carriage), links_per_twist, bases)
