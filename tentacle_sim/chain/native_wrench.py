"""The native m x B plugin in a chain: the spec edit that adds it, and the field as controls.

A native chain is the same MjSpec chain plus one ``tentacle_sim.magnetic`` plugin instance (the
magnetic bodies, their moments and moment points, exactly those `MagneticWrench` uses) and three
force-free actuators ``field_x``, ``field_y``, ``field_z`` whose controls are B [T] (nine more,
``gradient_<i><j>`` [T/m], when a gradient is wanted). Each external magnet k (a ``[[field.dipole]]``
or a coil of ``[[field.coil]]``) adds six more: ``dipole<k>_x``, ``_y``, ``_z`` (its centre [m]) and
``dipole<k>_mx``, ``_my``, ``_mz`` (its moment [A m^2]), world frame; the plugin evaluates its field
and gradient at every moment of the tentacle (`magnet_points.field_points`). MuJoCo then applies the
load inside ``mj_step`` (passive forces), so a field sequence and a magnet's path are a control
sequence (`control_sequence`): `mujoco.rollout` can run it on its own threads, and MuJoCo's viewer
shows the field as sliders. The field error acts on B before it is written, so it needs nothing here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Sequence

import mujoco
import numpy as np

from tentacle_sim.chain.builder import Chain, build_chain
from tentacle_sim.chain.magnet_points import field_points
from tentacle_sim.constants import MU0
from tentacle_sim.errors import SimulationDiverged
from tentacle_sim.magnetics.external import ExternalMagnets
from tentacle_sim.magnetics.sequences import KeyframeField, RotatingField, SumField
from tentacle_sim.magnetics.sources import ConstantField, FieldSource, PerturbedField
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.native.build import PLUGIN_NAME, load_plugin

__all__ = ["FIELD_ACTUATORS", "GRADIENT_ACTUATORS", "dipole_actuators", "MagneticPluginEdit", "build_native_chain",
           "PluginField", "field_controls", "dipole_count", "dipole_controls", "control_sequence", "reach_violation",
           "unsupported_by_plugin", "viewer_mjcf", "VIEWER_FIELD_RANGE", "INSTANCE_NAME"]

FIELD_ACTUATORS = ("field_x", "field_y", "field_z")
GRADIENT_ACTUATORS = tuple(f"gradient_{i}{j}" for i in "xyz" for j in "xyz")
"""``gradient_<i><j>`` carries dB_i/dx_j [T/m]."""


INSTANCE_NAME = "magnetic"
"""Name of the plugin instance in a native model (a lumen's model holds other plugins too)."""


def dipole_actuators(k: int) -> tuple[str, ...]:
    """Actuators of external dipole `k`: its centre x, y, z [m], then its moment x, y, z [A m^2]."""
    return tuple(f"dipole{k}_{c}" for c in ("x", "y", "z", "mx", "my", "mz"))


def _numbers(values: np.ndarray) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.asarray(values, float).ravel())  # round-trip exact


@dataclass(frozen=True)
class MagneticPluginEdit:
    """Spec edit: the plugin instance and the field actuators.

    Attributes:
        bodies: Names of the magnetic bodies.
        moments: Their moments in the body frame [A m^2], shape (n, 3).
        offsets: Where each moment sits in its body frame [m], shape (n, 3).
        joint: A joint to hang the (force-free) actuators on; actuators need a transmission.
        gradient: Also add the nine gradient actuators.
        ctrl_range: Slider range +-ctrl_range [T] for a viewer, or None (no limit: no clipping).
        interaction_bodies, interaction_moments, interaction_offsets: The interacting point
            dipoles (`magnet_points.magnet_points`): carrier names, moments [A m^2] and positions
            [m] in the carrier frames; empty without the interaction.
        interaction_pairs: Index pairs of interacting points, shape (npair, 2).
        external_count: External dipoles (six actuators each, `dipole_actuators`).
        external_bodies, external_moments, external_offsets: The moments their field acts on
            (`magnet_points.field_points`): carrier names, moments [A m^2] and positions [m] in the
            carrier frames.
        reach_bodies, reach_radii: Bodies whose origins a dipole must keep away from, and the
            section radius [m] of each (`magnetics.reach.too_close`).
    """

    bodies: tuple[str, ...]
    moments: np.ndarray
    offsets: np.ndarray
    joint: str
    gradient: bool = False
    ctrl_range: float | None = None
    interaction_bodies: tuple[str, ...] = ()
    interaction_moments: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    interaction_offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    interaction_pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=int))
    external_count: int = 0
    external_bodies: tuple[str, ...] = ()
    external_moments: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    external_offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    reach_bodies: tuple[str, ...] = ()
    reach_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __call__(self, spec: mujoco.MjSpec) -> None:
        load_plugin()
        spec.activate_plugin(PLUGIN_NAME)
        plugin = spec.add_plugin(name=INSTANCE_NAME, plugin_name=PLUGIN_NAME, active=True)
        plugin.config = {"bodies": " ".join(self.bodies), "moments": _numbers(self.moments),
                         "offsets": _numbers(self.offsets),
                         "interaction_bodies": " ".join(self.interaction_bodies),
                         "interaction_moments": _numbers(self.interaction_moments),
                         "interaction_offsets": _numbers(self.interaction_offsets),
                         "interaction_pairs": " ".join(str(int(i)) for i in np.ravel(self.interaction_pairs)),
                         "interaction_constant": f"{MU0 / (4 * np.pi):.17g}",
                         "external_count": str(int(self.external_count)),
                         "external_bodies": " ".join(self.external_bodies),
                         "external_moments": _numbers(self.external_moments),
                         "external_offsets": _numbers(self.external_offsets),
                         "reach_bodies": " ".join(self.reach_bodies), "reach_radii": _numbers(self.reach_radii)}
        names = FIELD_ACTUATORS + (GRADIENT_ACTUATORS if self.gradient else ())
        names += tuple(n for k in range(self.external_count) for n in dipole_actuators(k))
        for name in names:
            act = spec.add_actuator(name=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, target=self.joint)
            act.gainprm = np.zeros(10)  # no force of their own: the plugin reads their controls
            act.biasprm = np.zeros(10)
            if self.ctrl_range is not None and not name.startswith("dipole"):  # poses are never clipped
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                scale = 100.0 if name.startswith("gradient") else 1.0  # [T/m] sliders wider than [T]
                act.ctrlrange = [-scale * self.ctrl_range, scale * self.ctrl_range]
            else:
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def plugin_edit_for(chain: Chain, *, gradient: bool = False, ctrl_range: float | None = None,
                    external_count: int = 0) -> MagneticPluginEdit:
    """The edit that reproduces `MagneticWrench` on `chain` (same bodies, moments and points), with
    `external_count` external dipoles."""
    wrench = MagneticWrench(chain, ConstantField(np.zeros(3)))
    model = chain.model
    names = tuple(model.body(int(b)).name for b in wrench.body_ids)
    joint = model.joint(int(model.dof_jntid[chain.hinge_dofs[0]])).name
    edit = MagneticPluginEdit(names, wrench.moments_local.copy(), wrench.offsets.copy(), joint, gradient, ctrl_range)
    pts = wrench.interacting
    if pts is not None:
        edit = dataclasses.replace(edit, interaction_bodies=tuple(model.body(int(b)).name for b in pts.body_ids),
                                   interaction_moments=pts.moments_local.copy(),
                                   interaction_offsets=pts.offsets.copy(), interaction_pairs=pts.pairs.copy())
    if external_count:
        points = field_points(chain)
        moving = points.body >= 0  # a clamp-carried moment moves nothing (`MagneticWrench` skips it too)
        edit = dataclasses.replace(
            edit, external_count=int(external_count),
            external_bodies=tuple(model.body(int(b)).name for b in points.body_ids[moving]),
            external_moments=points.moments_local[moving].copy(), external_offsets=points.offsets[moving].copy(),
            reach_bodies=tuple(model.body(int(b)).name for b in chain.body_ids),
            reach_radii=np.array([b.radius for b in chain.layout.bodies], dtype=float))
    return edit


def build_native_chain(design, *, timestep: float = 1e-3, gravity: bool = True, insertion: bool = False,
                       spec_edits: Sequence = (), gradient: bool = False, ctrl_range: float | None = None,
                       links_per_twist: int = 1, external: ExternalMagnets | None = None) -> Chain:
    """`builder.build_chain` with the m x B load inside MuJoCo (see the module docstring).

    Args:
        external: The scenario's external magnets (six actuators each), or None (none).

    Raises:
        OSError: the plugin is unavailable (no compiler; see `tentacle_sim.native.build`).
    """
    options = dict(timestep=timestep, gravity=gravity, insertion=insertion, links_per_twist=links_per_twist)
    reference = build_chain(design, spec_edits=spec_edits, **options)
    edit = plugin_edit_for(reference, gradient=gradient, ctrl_range=ctrl_range,
                           external_count=len(external) if external is not None else 0)
    chain = build_chain(design, spec_edits=[*spec_edits, edit], **options)
    assert np.array_equal(chain.body_ids, reference.body_ids)  # the edit adds no bodies
    return chain


VIEWER_FIELD_RANGE = 0.05
"""Slider range of the field actuators in a viewer model, +-50 mT [T] (gradients +-5 T/m)."""


def viewer_mjcf(chain: Chain, field=None) -> str:
    """MJCF of `chain` with the plugin and the field as sliders (MuJoCo's viewer, `--mjcf`).

    Args:
        chain: A (numpy-path) chain; its spec is rebuilt with the plugin edit.
        field: Initial field [T] written as the actuators' keyframe, or None.
    """
    from tentacle_sim.chain.builder import build_spec

    edit = plugin_edit_for(chain, gradient=False, ctrl_range=VIEWER_FIELD_RANGE)
    spec = build_spec(chain.design, chain.layout, timestep=chain.model.opt.timestep,
                      gravity=bool(chain.model.opt.gravity.any()), insertion=chain.carriage_mocap >= 0,
                      links_per_twist=getattr(chain, "links_per_twist", 1))
    edit(spec)
    model = spec.compile()
    if field is not None:
        key = spec.add_key(name="field")
        key.ctrl = np.clip(np.asarray(field, float), -VIEWER_FIELD_RANGE, VIEWER_FIELD_RANGE)
        key.qpos = model.qpos0.copy()
        spec.compile()
    return spec.to_xml()


def unsupported_by_plugin(scenario) -> str | None:
    """Why `scenario` needs the numpy path (one line), or None when the plugin models all of it.

    The plugin models every load a scenario can hold: the homogeneous field with its error (written
    into the controls), the magnet-magnet interaction, external magnets and coils (their field and
    gradient at every moment). Only a field source with a spatial gradient that is not known to be
    homogeneous would need the gradient actuators, and no scenario file can write one.
    """
    if not _homogeneous(scenario.field):
        return "the applied field has a spatial gradient, which a scenario's model carries no actuators for"
    return None


def _homogeneous(source) -> bool:
    """Whether `source` is one of the homogeneous sources (gradient zero at every instant)."""
    if isinstance(source, PerturbedField):
        return _homogeneous(source.nominal)
    if isinstance(source, SumField):
        return all(_homogeneous(s) for s in source.sources)
    return isinstance(source, (ConstantField, KeyframeField, RotatingField))


def field_controls(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray | None]:
    """Control indices of the field actuators (3,) and of the gradient ones (9,) or None."""
    field = np.array([model.actuator(n).id for n in FIELD_ACTUATORS])
    try:
        grad = np.array([model.actuator(n).id for n in GRADIENT_ACTUATORS])
    except KeyError:
        grad = None
    return field, grad


def dipole_count(model: mujoco.MjModel) -> int:
    """How many external dipoles a native model has actuators for."""
    k = 0
    while mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, dipole_actuators(k)[0]) >= 0:
        k += 1
    return k


def dipole_controls(model: mujoco.MjModel, count: int) -> np.ndarray:
    """Control indices of `count` external dipoles, shape (count, 6): centre x y z, moment x y z.

    Raises:
        ValueError: the model has actuators for another number of external magnets (it was built
            for another scenario: a magnet would be missing, or silently off).
    """
    if dipole_count(model) != count:
        raise ValueError(f"the native model has actuators for {dipole_count(model)} external magnets, not {count}: "
                         "build it with build_native_chain(..., external=...) of the same magnets")
    return np.array([[model.actuator(n).id for n in dipole_actuators(k)] for k in range(count)],
                    dtype=int).reshape(count, 6)


def control_sequence(model: mujoco.MjModel, field: FieldSource, external: ExternalMagnets,
                     times: np.ndarray, fields: np.ndarray | None = None) -> np.ndarray:
    """The controls (n, nu) that replay `field` (errors included) and the `external` magnets at
    `times` [s] on a native model: what `PluginField` writes step by step, for `mujoco.rollout`.

    Args:
        fields: B at `times` [T], (n, 3), when already evaluated (vectorized), else None.

    Raises:
        ValueError: the model's actuators are not those of `external` (`dipole_controls`).
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    out = np.zeros((len(times), model.nu))
    field_ids, gradient_ids = field_controls(model)
    out[:, field_ids] = [field.field(t) for t in times] if fields is None else fields
    if gradient_ids is not None:
        out[:, gradient_ids] = [np.asarray(field.gradient(t), float).ravel() for t in times]
    ids = dipole_controls(model, len(external))
    for k, magnet in enumerate(external.magnets):
        positions, moments = magnet.poses(times)
        out[:, ids[k]] = np.concatenate([positions, moments], axis=1)
    return out


def _reach_state(model: mujoco.MjModel) -> int:
    """Where the plugin keeps the reach check in ``plugin_state``, or -1 (no external dipoles)."""
    instance = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, INSTANCE_NAME)
    if instance < 0 or model.plugin_statenum[instance] < 4:
        return -1
    return int(model.plugin_stateadr[instance])


def reach_violation(model: mujoco.MjModel, data: mujoco.MjData, external: ExternalMagnets,
                    adr: int | None = None) -> str | None:
    """The message of the first instant an external dipole came within the section radius of the
    tentacle (the plugin keeps it in its state: time, dipole, body id, radius), as `MagneticWrench`
    raises it; None if none did. `adr`: the state's address, when known."""
    adr = _reach_state(model) if adr is None else adr
    if adr < 0 or data.plugin_state[adr] < 0:
        return None
    t, k, body, radius = data.plugin_state[adr:adr + 4]
    return (f"external magnet {external.magnets[int(k)].name!r} came within the section radius ({radius * 1e3:g} mm) "
            f"of {model.body(int(body)).name} at t = {t:.6g} s, where the point-dipole model breaks down; "
            "keep the magnet's path farther from the tentacle")


POSE_BLOCK = 256
"""Steps of external-magnet poses `PluginField` evaluates at a time."""


class PluginField:
    """Simulator hook: writes B(t) (and its gradient), and the external magnets' poses, into the
    plugin's controls before each step.

    Args:
        model: A native chain's model (built with the same external magnets).
        field: The applied field source (errors included).
        external: The external magnets.

    Raises:
        ValueError: the model lacks actuators for the external magnets; or, at a step, `field`
            has a gradient and the model no gradient actuators (it would be dropped).
    """

    def __init__(self, model: mujoco.MjModel, field: FieldSource, external: ExternalMagnets = ExternalMagnets()):
        self.model = model
        self.field = field
        self.external = external
        self.field_ids, self.gradient_ids = field_controls(model)
        # a source not known to be homogeneous, on a model without gradient actuators: its gradient
        # is checked every step rather than dropped
        self._check_gradient = self.gradient_ids is None and not _homogeneous(field)
        self.dipole_ids = dipole_controls(model, len(external)).ravel()
        self._reach = _reach_state(model)
        self._dt = float(model.opt.timestep)
        self._poses: dict[float, np.ndarray] = {}  # t -> the magnets' pose controls, a block ahead
        self.last_field = np.zeros(3)

    def before_step(self, data: mujoco.MjData, t: float) -> None:
        b = np.asarray(self.field.field(t), dtype=float)
        self.last_field = b
        data.ctrl[self.field_ids] = b
        if self.gradient_ids is not None:
            data.ctrl[self.gradient_ids] = np.asarray(self.field.gradient(t), float).ravel()
        elif self._check_gradient and np.asarray(self.field.gradient(t), float).any():
            raise ValueError(f"the field source has a spatial gradient at t = {t:.6g} s and the native model no "
                             "gradient actuators: build it with build_native_chain(..., gradient=True)")
        if len(self.dipole_ids):
            message = reach_violation(self.model, data, self.external, self._reach)  # of the step before
            if message:
                raise SimulationDiverged(message)
            row = self._poses.get(t)
            if row is None:
                row = self._pose_block(t)
            data.ctrl[self.dipole_ids] = row

    def _pose_block(self, t: float) -> np.ndarray:
        """The pose controls at `t` and the next `POSE_BLOCK` - 1 steps (t += timestep, as MuJoCo
        counts), evaluated at once: one vectorized keyframe lookup instead of one per step."""
        times = [t]
        for _ in range(POSE_BLOCK - 1):
            times.append(times[-1] + self._dt)
        rows = np.concatenate([np.concatenate(m.poses(times), axis=1) for m in self.external.magnets], axis=1)
        self._poses = dict(zip(times, rows))
        return rows[0]
