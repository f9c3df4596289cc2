"""Physics settings of a task scene: control rate, substeps, solver and contact parameters.

The defaults are chosen by measurement (`benchmarks/grasp_hold.py`, numbers in `docs/sim.md`): a
retargeted GRAB grasp, lifted off the table, holds for 5 s without any support force. What matters
(see `../shared/DESIGN.md`): elliptic friction cones with `impratio` 10 make friction as stiff as the
normal direction (with the default pyramidal cone and `impratio` 1 a held object creeps out), and
torsional friction (`condim` 4) on the object's contacts stops it spinning about the contact normal.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import mujoco

_SOLVERS = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG, "pgs": mujoco.mjtSolver.mjSOL_PGS}


@dataclasses.dataclass(frozen=True)
class PhysicsConfig:
    """How a task scene is simulated."""

    control_hz: float = 60.0
    """Control (policy) rate [Hz]; the expert trajectory is sampled at this rate."""
    substeps: int = 4
    """Physics steps per control step; the timestep is `1 / (control_hz * substeps)`."""
    solver: Literal["newton", "cg", "pgs"] = "newton"
    """MuJoCo's constraint solver."""
    iterations: int = 100
    """Most constraint-solver iterations per physics step (MuJoCo's default; Newton usually stops at its
    tolerance after a few). Measured: 20 iterations with 10 line-search steps fail to converge on a
    squeezed object with `impratio` 10 and launch it at 6 m/s."""
    ls_iterations: int = 50
    """Most line-search iterations per solver iteration (MuJoCo's default)."""
    impratio: float = 10.0
    """Frictional-to-normal constraint impedance ratio (elliptic cones)."""
    object_friction: tuple[float, float, float] = (1.0, 0.01, 0.0001)
    """Object sliding, torsional [m] and rolling [m] friction (a contact takes the larger of its two geoms')."""
    object_condim: int = 4
    """Contact dimensionality of the object's geoms: 3 = sliding, 4 = + torsional, 6 = + rolling."""
    object_density: float | None = None
    """Object density [kg/m^3] overriding the demo's (`ObjectGeometry.density`); None keeps it."""
    object_mass: float | None = None
    """Object mass [kg] overriding everything else (an articulated object's parts share it as their
    hints do); None keeps the demo's mass or density."""
    hinge_damping: float | None = None
    """An articulated object's joint damping [N m s/rad]; None keeps the object's (ARCTIC: its URDF's,
    0-0.5)."""
    hinge_friction: float | None = None
    """An articulated object's joint dry friction [N m] (MuJoCo's `frictionloss`); None keeps the
    object's (ARCTIC: its URDF's, 0-1)."""

    def __post_init__(self) -> None:
        if not self.control_hz > 0 or self.substeps < 1:
            raise ValueError(f"control_hz must be > 0 and substeps >= 1, got {self.control_hz}, {self.substeps}")
        if self.solver not in _SOLVERS:
            raise ValueError(f"unknown solver {self.solver!r}; known: {sorted(_SOLVERS)}")
        if self.object_condim not in (1, 3, 4, 6):
            raise ValueError(f"object_condim must be 1, 3, 4 or 6, got {self.object_condim}")

    @property
    def timestep(self) -> float:
        """Physics timestep [s]."""
        return 1.0 / (self.control_hz * self.substeps)

    def at_rate(self, control_hz: float) -> PhysicsConfig:
        """The same physics at another control rate: substeps rescaled to keep the timestep (at least 1)."""
        substeps = max(1, round(self.substeps * self.control_hz / control_hz))
        return dataclasses.replace(self, control_hz=control_hz, substeps=substeps)

    def apply(self, spec: mujoco.MjSpec) -> None:
        """Write the solver options into `spec` (geom properties are set where the object is built)."""
        opt = spec.option
        opt.timestep = self.timestep
        opt.solver = _SOLVERS[self.solver]
        opt.iterations = self.iterations
        opt.ls_iterations = self.ls_iterations
        opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        opt.impratio = self.impratio
        opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
