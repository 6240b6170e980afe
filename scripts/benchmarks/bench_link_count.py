"""Per-step cost and accuracy of the chain against its number of links, and of the alternatives.

    python scripts/benchmarks/bench_link_count.py [--links 10 20 40 80 160 320] [--variants NAME ...]
                                                  [--repeats 5] [--settle 0.6] [--no-accuracy] [--profile]
    python scripts/benchmarks/bench_link_count.py --der-rod [--links ...] [--settle 2.0]

The tentacle is the paper's 20 mm single segment with its N52 tip magnet
(`tentacle_sim.testing.reference.tip_magnet_design`), gravity off, at the default scenario step of
5 ms; n links means the clamp-to-magnet stretch (16.4 mm) is cut into n elements (link_length =
16.4 mm / n; the 0.4 mm beyond the magnet adds round(n / 41) more).

For every n and variant it prints:
  * the median cost of one `mj_step` and of one `Simulator.step` (m x B wrench in Python, then
    `mj_step`) over `--repeats` timings, interleaved across variants so they see the same machine
    load (the ratio to the default in the same run is the number to trust on a shared machine);
  * the relative error of the dynamic run settled for `--settle` seconds against the tip-couple
    closed forms theta = m B sin(phi - theta) l / K (bend: K = EI, twist: K = GJ; B = 10 mT, phi =
    90 deg), and of the tip angle of a hard-magnetic elastica (magnetized rod, lambda = 5, phi = 90
    deg) against solve_bvp (`tentacle_sim.testing.reference`, as tests/test_core_physics.py);
  * how far the settled bend and twist under a field that does both (3D) lie from the default
    chain's at the same n and from the static equilibrium of a 320-link chain;
  * whether the run stayed finite (stability at the 5 ms step).
`--der-rod` measures instead a prototype of MuJoCo's 1D flex (discrete elastic rod, `der_rod_xml`)
under the same tip couples. `--profile` adds MuJoCo's own stage timers (`data.timer`) and timings of the stages called alone.
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Callable

import mujoco
import numpy as np

from tentacle_sim.chain.builder import Chain, build_chain
from tentacle_sim.chain.metrics import magnet_poses
from tentacle_sim.chain.simulator import Simulator
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.magnetics.sources import ConstantField
from tentacle_sim.testing.reference import (DIAMETER, ECOFLEX, EI0, ELASTIC_LENGTH, ELASTICA_FIELD, GJ0,
                                            SEGMENT_LENGTH, closed_form_angle, elastica_field,
                                            elastica_rod_design, elastica_tip_angle, n52_moment,
                                            rod_tip_angle, tip_couple_field, tip_magnet_design)

TIMESTEP = 5e-3  # [s], the shipped scenarios' step
FIELD = ELASTICA_FIELD  # [T], of the tip couples too
PHI = math.pi / 2  # field angle from the moment [rad]
ROD_LAMBDA = 5.0  # m B L^2 / EI of the hard-magnetic elastica


def _integrator(value: mujoco.mjtIntegrator) -> Callable[[mujoco.MjSpec], None]:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.option.integrator = value
    return edit


def _jacobian(value: mujoco.mjtJacobian) -> Callable[[mujoco.MjSpec], None]:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.option.jacobian = value
    return edit


def _solver(value: mujoco.mjtSolver) -> Callable[[mujoco.MjSpec], None]:
    def edit(spec: mujoco.MjSpec) -> None:
        spec.option.solver = value
    return edit


def _no_contact(spec: mujoco.MjSpec) -> None:
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT


def _ball_joints(spec: mujoco.MjSpec) -> None:
    """One ball joint per link instead of three hinges (isotropic stiffness: the bending one)."""
    for body in spec.bodies:
        joints = {j.name.rsplit("_", 1)[-1]: j for j in body.joints}
        if set(joints) != {"bend1", "bend2", "twist"}:
            continue
        k, c = joints["bend1"].stiffness[0], joints["bend1"].damping[0]
        for j in joints.values():
            spec.delete(j)
        ball = body.add_joint(name=f"{body.name}_ball", type=mujoco.mjtJoint.mjJNT_BALL)
        ball.stiffness = [k, 0.0, 0.0]
        ball.damping = [c, 0.0, 0.0]


I, J, S = mujoco.mjtIntegrator, mujoco.mjtJacobian, mujoco.mjtSolver
VARIANTS: dict[str, tuple[tuple[Callable[[mujoco.MjSpec], None], ...], int]] = {
    "discrete (default)": ((), 1),
    "implicitfast": ((_integrator(I.mjINT_IMPLICITFAST),), 1),
    "euler": ((_integrator(I.mjINT_EULER),), 1),
    "implicit": ((_integrator(I.mjINT_IMPLICIT),), 1),
    "discrete+jac dense": ((_jacobian(J.mjJAC_DENSE),), 1),
    "discrete+jac sparse": ((_jacobian(J.mjJAC_SPARSE),), 1),
    "discrete+CG": ((_solver(S.mjSOL_CG),), 1),
    "discrete, no contact": ((_no_contact,), 1),
    "ball joints": ((_ball_joints,), 1),
    "links_per_twist=4": ((), 4),
    "links_per_twist=16": ((), 16),
    "one twist per stretch": ((), 1000),
}
"""Variant name -> (spec edits after `build_spec`, `links_per_twist` of `build_chain`)."""

SLOW_VARIANTS = ("implicit", "ball joints")
"""Variants run only up to `--max-slow` links (LU factorization; no cheaper than the default)."""

OUT_OF_PLANE = 0.015 * np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0)
"""Field [T] that both bends and twists the tip magnet (its moment is along world x)."""


def make_chain(design, variant: str) -> Chain:
    edits, links_per_twist = VARIANTS[variant]
    return build_chain(design, timestep=TIMESTEP, gravity=False, spec_edits=edits,
                       links_per_twist=links_per_twist)


def tip_design(n: int):
    return tip_magnet_design(link_length=ELASTIC_LENGTH / n)


def settle(chain: Chain, field: np.ndarray, seconds: float) -> Simulator:
    """A simulator under a constant `field` [T] run for `seconds` [s] from the straight rest state."""
    sim = Simulator(chain, [MagneticWrench(chain, ConstantField(field))])
    sim.run_until(seconds)
    mujoco.mj_kinematics(chain.model, sim.data)
    return sim


def tip_couple_errors(chain: Chain, seconds: float) -> tuple[float, float]:
    """Relative errors of the settled bend and twist against the tip-couple closed forms."""
    out = []
    for mode, stiffness in (("bend", EI0), ("twist", GJ0)):
        sim = settle(chain, tip_couple_field(FIELD, PHI, mode), seconds)
        pose = magnet_poses(chain, sim.data)[0]
        got = pose.bend if mode == "bend" else abs(pose.twist)
        want = closed_form_angle(n52_moment(), FIELD, PHI, ELASTIC_LENGTH, stiffness)
        out.append(abs(got - want) / want)
    return out[0], out[1]


def rod_design(n: int):
    return elastica_rod_design(ROD_LAMBDA, link_length=SEGMENT_LENGTH / n, b=FIELD)


def rod_error(chain: Chain, reference: float, seconds: float) -> float:
    """Relative error of the settled tip angle of the magnetized rod against the elastica."""
    sim = settle(chain, elastica_field(FIELD, PHI), seconds)
    return abs(rod_tip_angle(chain, sim.data) - reference) / reference


def step_costs(chains: dict[str, Chain], repeats: int, steps: int) -> dict[str, tuple[float, float]]:
    """Median [s] of one `mj_step` and one `Simulator.step` per variant, timed interleaved."""
    field = tip_couple_field(FIELD, PHI, "bend")
    sims = {}
    for name, chain in chains.items():
        sim = Simulator(chain, [MagneticWrench(chain, ConstantField(field))])
        sim.step(10)  # off the rest state, wrench applied
        sims[name] = sim
    raw = {name: [] for name in chains}
    loop = {name: [] for name in chains}
    for _ in range(repeats):
        for name, sim in sims.items():
            m, d = sim.model, sim.data
            t0 = time.perf_counter()
            for _ in range(steps):
                mujoco.mj_step(m, d)
            raw[name].append((time.perf_counter() - t0) / steps)
            t0 = time.perf_counter()
            sim.step(steps)
            loop[name].append((time.perf_counter() - t0) / steps)
    return {name: (float(np.median(raw[name])), float(np.median(loop[name]))) for name in chains}


def profile(chain: Chain, repeats: int, steps: int) -> None:
    """MuJoCo's stage timers over `steps` steps, and some stages timed alone [us]."""
    m = chain.model
    sim = Simulator(chain, [MagneticWrench(chain, ConstantField([0.0, 0.0, FIELD]))])
    sim.step(10)
    d = sim.data
    for t in range(mujoco.mjtTimer.mjNTIMER.value):
        d.timer[t].duration, d.timer[t].number = 0.0, 0
    sim.step(steps)
    timers = {}
    for name, member in mujoco.mjtTimer.__members__.items():
        if name == "mjNTIMER":
            continue
        tm = d.timer[member.value]
        if tm.number:
            timers[name[len("mjTIMER_"):].lower()] = tm.duration / tm.number * 1e6
    print("    data.timer [us/call]: " + ", ".join(f"{k} {v:.0f}" for k, v in timers.items() if v >= 1))

    def alone(fn) -> float:
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(steps):
                fn(m, d)
            ts.append((time.perf_counter() - t0) / steps)
        return float(np.median(ts)) * 1e6

    stages = {"mj_step": mujoco.mj_step, "mj_fwdPosition": mujoco.mj_fwdPosition, "mj_crb": mujoco.mj_crb,
              "mj_factorM": mujoco.mj_factorM, "mj_fwdVelocity": mujoco.mj_fwdVelocity,
              "mj_fwdAcceleration": mujoco.mj_fwdAcceleration, "mj_collision": mujoco.mj_collision}
    print("    alone [us]: " + ", ".join(f"{k} {alone(fn):.0f}" for k, fn in stages.items()))


FINE_LINKS = 320
"""Links of the 3D reference: the default chain's static equilibrium (tentacle_sim.statics.field_response)."""


def fine_pose() -> tuple[float, float]:
    """(bend, twist) [rad] of the tip magnet under `OUT_OF_PLANE`: static solver, `FINE_LINKS` links."""
    from tentacle_sim.statics.field_response import static_equilibrium

    magnet = static_equilibrium(build_chain(tip_design(FINE_LINKS), gravity=False), OUT_OF_PLANE).magnets[0]
    return magnet.bend, magnet.twist


def pose_deviation(chain: Chain, references: list, seconds: float) -> tuple[tuple[float, float], list[float]]:
    """Settled (bend, twist) [rad] under `OUT_OF_PLANE`, and its largest deviation from each reference
    (bend, twist) [rad] (nan for a reference not known yet)."""
    pose = magnet_poses(chain, settle(chain, OUT_OF_PLANE, seconds).data)[0]
    got = (pose.bend, pose.twist)
    return got, [math.nan if r is None else max(abs(got[0] - r[0]), abs(got[1] - r[1])) for r in references]


def der_rod_xml(n: int, timestep: float = TIMESTEP) -> str:
    """MuJoCo's 1D flex (discrete elastic rod) for the 16.4 mm clamp-to-magnet stretch, n free edges.

    A prototype, not the project's model: one extra edge is clamped behind the root (the
    full-segment offset of MuJoCo's docs, which makes the end conditions those of a cantilever); the
    flex radius must be below the edge length, so the rod is drawn thinner (r = 0.4 h) with E and G
    scaled by (R / r)^4 to keep EI and GJ; stretching is held by edge equality constraints.
    """
    h = ELASTIC_LENGTH / n
    r = min(DIAMETER / 2, 0.4 * h)
    scale = (DIAMETER / 2 / r) ** 4
    mass = ECOFLEX.density * math.pi * DIAMETER**2 / 4 * h * (n + 2)
    return f"""<mujoco><option timestep="{timestep}" integrator="discrete" solver="Newton" gravity="0 0 0"/>
<worldbody><body name="mount">
<flexcomp name="rod" type="grid" dim="1" count="{n + 2} 1 1" spacing="{h} 1 1" pos="{(ELASTIC_LENGTH - h) / 2} 0 0"
  radius="{r}" mass="{mass}">
<pin id="0 1"/><edge equality="true"/>
<elasticity young="{ECOFLEX.youngs_modulus * scale}" shear="{ECOFLEX.shear_modulus * scale}" damping="0.02"
  section="circle"/>
<contact contype="0" conaffinity="0"/>
</flexcomp></body></worldbody></mujoco>"""


def der_rod_row(n: int, repeats: int, seconds: float) -> str:
    """Cost per step (twist load) and tip-couple errors of the DER rod; the couple m B sin(phi - angle) of the
    tip magnet is applied every step, as two opposite vertex forces on the last edge (bend) or as a
    torque on its twist hinge (twist)."""
    model = mujoco.MjModel.from_xml_string(der_rod_xml(n))
    data = mujoco.MjData(model)
    a, b = model.body(f"rod_{n}").id, model.body(f"rod_{n + 1}").id
    twist_dof = model.jnt_dofadr[model.joint("rod_twist").id]
    twist_qpos = model.jnt_qposadr[model.joint("rod_twist").id]
    mb = n52_moment() * FIELD

    def step(mode: str) -> None:
        if mode == "bend" and np.isfinite(data.xpos[b]).all():
            edge = data.xpos[b] - data.xpos[a]
            length = np.linalg.norm(edge)
            angle = math.atan2(edge[2], edge[0])
            normal = np.array([-math.sin(angle), 0.0, math.cos(angle)])
            force = mb * math.sin(PHI - angle) / length * normal
            data.xfrc_applied[b, :3], data.xfrc_applied[a, :3] = force, -force
        else:
            data.qfrc_applied[twist_dof] = mb * math.sin(PHI - data.qpos[twist_qpos])
        mujoco.mj_step(model, data)

    steps = max(5, 8000 // n)
    costs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            step("twist")  # stable at every n here (the bend couple is not, see docs/performance.md)
        costs.append((time.perf_counter() - t0) / steps)
    errors = []
    for mode, stiffness in (("bend", EI0), ("twist", GJ0)):
        mujoco.mj_resetData(model, data)
        for _ in range(int(round(seconds / model.opt.timestep))):
            step(mode)
            if not np.isfinite(data.qpos).all() or np.linalg.norm(data.xpos[b] - data.xpos[a]) < 1e-12:
                break
        edge = data.xpos[b] - data.xpos[a]
        got = math.atan2(edge[2], edge[0]) if mode == "bend" else data.qpos[twist_qpos]
        want = closed_form_angle(n52_moment(), FIELD, PHI, ELASTIC_LENGTH, stiffness)
        ok = np.isfinite(data.qpos).all() and abs(np.linalg.norm(edge) * n / ELASTIC_LENGTH - 1) < 0.01
        errors.append(f"{abs(got - want) / want:9.2e}" if ok else f"{'diverged':>9}")
    return (f"{n:>4} {model.nv:>5} {np.median(costs) * 1e6:12.1f}  {errors[0]} {errors[1]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--links", type=int, nargs="+", default=[10, 20, 40, 80, 160, 320])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS), metavar="NAME")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--settle", type=float, default=0.6, help="settling time of the dynamic runs [s]")
    parser.add_argument("--no-accuracy", action="store_true")
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--max-slow", type=int, default=80, help=f"largest n for {', '.join(SLOW_VARIANTS)}")
    parser.add_argument("--der-rod", action="store_true", help="only the 1D flex (DER rod) prototype")
    args = parser.parse_args()
    if args.der_rod:
        print(f"MuJoCo {mujoco.__version__} 1D flex rod (prototype), timestep {TIMESTEP * 1e3:g} ms, median of "
              f"{args.repeats}, settled for {args.settle:g} s")
        print(f"{'n':>4} {'nv':>5} {'step [us]':>12}  {'bend err':>9} {'twist err':>9}")
        for n in args.links:
            print(der_rod_row(n, args.repeats, args.settle), flush=True)
        return
    print(f"MuJoCo {mujoco.__version__}; timestep {TIMESTEP * 1e3:g} ms; median of {args.repeats} timings; "
          f"settled for {args.settle:g} s")
    print(f"3D: largest |bend or twist| difference [deg] under B = {(OUT_OF_PLANE * 1e3).round(2).tolist()} mT "
          f"from the default chain at the same n (vs dflt) and from the static equilibrium at {FINE_LINKS} links "
          f"(vs fine)")
    reference = math.nan if args.no_accuracy else elastica_tip_angle(ROD_LAMBDA, PHI)
    fine = None if args.no_accuracy else fine_pose()
    header = (f"{'n':>4} {'bodies':>6} {'nv':>4}  {'variant':<22} {'mj_step [us]':>12} {'Sim.step [us]':>13} "
              f"{'/ default':>9}  {'bend err':>9} {'twist err':>9} {'rod err':>9} {'3D vs dflt':>10} {'3D vs fine':>10}")
    for n in args.links:
        print(header)
        names = [v for v in args.variants if v not in SLOW_VARIANTS or n <= args.max_slow]
        chains = {v: make_chain(tip_design(n), v) for v in names}
        costs = step_costs(chains, args.repeats, max(5, 8000 // n))
        ref_cost = costs.get("discrete (default)", (math.nan, math.nan))[1]
        pose_ref = None
        for v, chain in chains.items():
            raw, loop = costs[v]
            cols = ""
            if not args.no_accuracy:
                try:
                    bend, twist = tip_couple_errors(chain, args.settle)
                    rod = rod_error(make_chain(rod_design(n), v), reference, args.settle)
                    pose, (dev, dev_fine) = pose_deviation(chain, [pose_ref, fine], args.settle)
                    if v == "discrete (default)":
                        pose_ref, dev = pose, 0.0
                    cols = (f"{bend:9.2e} {twist:9.2e} {rod:9.2e} {math.degrees(dev):10.2e} "
                            f"{math.degrees(dev_fine):10.2e}")
                except SimulationDiverged as exc:
                    cols = f"diverged: {exc}"
            print(f"{n:>4} {len(chain.layout.bodies):>6} {chain.model.nv:>4}  {v:<22} {raw * 1e6:12.1f} "
                  f"{loop * 1e6:13.1f} {loop / ref_cost:9.2f}  {cols}", flush=True)
        if args.profile:
            profile(chains.get("discrete (default)") or make_chain(tip_design(n), "discrete (default)"),
                    args.repeats, max(5, 8000 // n))


if __name__ == "__main__":
    main()
