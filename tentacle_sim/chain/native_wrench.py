"""The native m x B plugin in a chain: the spec edit that adds it, and the field as controls.

A native chain is the same MjSpec chain plus one ``tentacle_sim.magnetic`` plugin instance (the
magnetic bodies, their moments and moment points, exactly those `MagneticWrench` uses) and three
force-free actuators ``field_x``, ``field_y``, ``field_z`` whose controls are B [T] (nine more,
``gradient_<i><j>`` [T/m], when a gradient is wanted). MuJoCo then applies the load inside
``mj_step`` (passive forces), so a field sequence is a control sequence: `mujoco.rollout` can run
it on its own threads, and MuJoCo's viewer shows the field as sliders.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import mujoco
import numpy as np

from tentacle_sim.chain.builder import Chain, build_chain
from tentacle_sim.constants import MU0
from tentacle_sim.magnetics.sources import ConstantField, FieldSource
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.native.build import PLUGIN_NAME, load_plugin

__all__ = ["FIELD_ACTUATORS", "GRADIENT_ACTUATORS", "MagneticPluginEdit", "build_native_chain", "PluginField",
           "field_controls", "unsupported_by_plugin", "viewer_mjcf", "VIEWER_FIELD_RANGE"]

FIELD_ACTUATORS = ("field_x", "field_y", "field_z")
GRADIENT_ACTUATORS = tuple(f"gradient_{i}{j}" for i in "xyz" for j in "xyz")
"""``gradient_<i><j>`` carries dB_i/dx_j [T/m]."""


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

    def __call__(self, spec: mujoco.MjSpec) -> None:
        load_plugin()
        spec.activate_plugin(PLUGIN_NAME)
        plugin = spec.add_plugin(name="magnetic", plugin_name=PLUGIN_NAME, active=True)
        plugin.config = {"bodies": " ".join(self.bodies), "moments": _numbers(self.moments),
                         "offsets": _numbers(self.offsets),
                         "interaction_bodies": " ".join(self.interaction_bodies),
                         "interaction_moments": _numbers(self.interaction_moments),
                         "interaction_offsets": _numbers(self.interaction_offsets),
                         "interaction_pairs": " ".join(str(int(i)) for i in np.ravel(self.interaction_pairs)),
                         "interaction_constant": f"{MU0 / (4 * np.pi):.17g}"}
        names = FIELD_ACTUATORS + (GRADIENT_ACTUATORS if self.gradient else ())
        for name in names:
            act = spec.add_actuator(name=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, target=self.joint)
            act.gainprm = np.zeros(10)  # no force of their own: the plugin reads their controls
            act.biasprm = np.zeros(10)
            if self.ctrl_range is not None:
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                scale = 100.0 if name.startswith("gradient") else 1.0  # [T/m] sliders wider than [T]
                act.ctrlrange = [-scale * self.ctrl_range, scale * self.ctrl_range]
            else:
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def plugin_edit_for(chain: Chain, *, gradient: bool = False, ctrl_range: float | None = None) -> MagneticPluginEdit:
    """The edit that reproduces `MagneticWrench` on `chain` (same bodies, moments and points)."""
    wrench = MagneticWrench(chain, ConstantField(np.zeros(3)))
    names = tuple(chain.model.body(int(b)).name for b in wrench.body_ids)
    joint = chain.model.joint(int(chain.model.dof_jntid[chain.hinge_dofs[0]])).name
    pts = wrench.interacting
    if pts is None:
        return MagneticPluginEdit(names, wrench.moments_local.copy(), wrench.offsets.copy(), joint, gradient,
                                  ctrl_range)
    return MagneticPluginEdit(names, wrench.moments_local.copy(), wrench.offsets.copy(), joint, gradient, ctrl_range,
                              tuple(chain.model.body(int(b)).name for b in pts.body_ids), pts.moments_local.copy(),
                              pts.offsets.copy(), pts.pairs.copy())


def build_native_chain(design, *, timestep: float = 1e-3, gravity: bool = True, insertion: bool = False,
                       spec_edits: Sequence = (), gradient: bool = False, ctrl_range: float | None = None,
                       links_per_twist: int = 1) -> Chain:
    """`builder.build_chain` with the m x B load inside MuJoCo (see the module docstring).

    Raises:
        OSError: the plugin is unavailable (no compiler; see `tentacle_sim.native.build`).
    """
    options = dict(timestep=timestep, gravity=gravity, insertion=insertion, links_per_twist=links_per_twist)
    reference = build_chain(design, spec_edits=spec_edits, **options)
    edit = plugin_edit_for(reference, gradient=gradient, ctrl_range=ctrl_range)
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
    """Why `scenario` needs the numpy path (one line), or None when the plugin models all of it."""
    external = getattr(scenario, "external", None)
    if external is not None and len(external):
        return "the native plugin does not model external magnets ([[field.dipole]])"
    return None


def field_controls(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray | None]:
    """Control indices of the field actuators (3,) and of the gradient ones (9,) or None."""
    field = np.array([model.actuator(n).id for n in FIELD_ACTUATORS])
    try:
        grad = np.array([model.actuator(n).id for n in GRADIENT_ACTUATORS])
    except KeyError:
        grad = None
    return field, grad


class PluginField:
    """Simulator hook: writes B(t) (and its gradient) into the plugin's controls before each step.

    Args:
        model: A native chain's model.
        field: The applied field source (errors included).
    """

    def __init__(self, model: mujoco.MjModel, field: FieldSource):
        self.field = field
        self.field_ids, self.gradient_ids = field_controls(model)
        self.last_field = np.zeros(3)

    def before_step(self, data: mujoco.MjData, t: float) -> None:
        b = np.asarray(self.field.field(t), dtype=float)
        self.last_field = b
        data.ctrl[self.field_ids] = b
        if self.gradient_ids is not None:
            data.ctrl[self.gradient_ids] = np.asarray(self.field.gradient(t), float).ravel()
