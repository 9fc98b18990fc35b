"""The numeric model of the robot: the generated functions with the parameters bound.

Like Pinocchio's ``Model``, a :class:`Robot` is constant: the parameters and
the loaded functions.  Every method takes the state explicitly, either one
state (``q`` of shape (nq,)) or a batch (``q`` of shape (n, nq)); a batch is
evaluated in one call into compiled code.  The sizes are the model variant's
(``compliance.axes``: :func:`spacemanip.model.layout.variant`), read from the manifest.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from spacemanip.config.params import Params, load_params
from spacemanip.model.backend import GeneratedFunction, load_function, resolve_backend
from spacemanip.model.layout import manifest, variant

__all__ = ["Robot"]

_ZEROS = {6: np.zeros(6)}  # read-only default wrench / constraint acceleration
_ZEROS[6].flags.writeable = False


QUATERNION_TOLERANCE = 1e-6  # |‖q‖ − 1| a state's base quaternion may be off: the integrators renormalize it


def _check_quaternion(q, nq: int, w: int) -> None:
    """Refuse a configuration whose base quaternion (``q[w : w + 4]``) is not unit (a rotation of determinant ‖q‖⁴)."""
    if len(q) != nq:
        return  # the generated function's own check names the shape
    n2 = float(q[w] * q[w] + q[w + 1] * q[w + 1] + q[w + 2] * q[w + 2] + q[w + 3] * q[w + 3])
    if not abs(n2 - 1.0) <= 2 * QUATERNION_TOLERANCE:  # ‖q‖² − 1 ≈ 2 (‖q‖ − 1); NaN fails too
        norm = math.sqrt(n2) if n2 >= 0 else n2
        raise ValueError(
            f"q[{w}:{w + 4}]: the base quaternion must have norm 1 (within {QUATERNION_TOLERANCE:g}), got {norm:.9g}"
        )


def _check_quaternions(q: np.ndarray, nq: int, w: int) -> None:
    if q.shape == (nq, 1):  # one configuration as a column (the generated functions take it): checked, not skipped
        _check_quaternion(q[:, 0], nq, w)
    elif q.shape[1] == nq and len(q):  # any other shape: the generated function's own check names it
        n = np.linalg.norm(q[:, w : w + 4], axis=1)
        bad = ~(np.abs(n - 1.0) <= QUATERNION_TOLERANCE)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(
                f"q[{i}, {w}:{w + 4}]: the base quaternion must have norm 1 (within {QUATERNION_TOLERANCE:g}), "
                f"got {n[i]:.9g}"
            )


def _is_batch(q: np.ndarray) -> bool:
    ndim = getattr(q, "ndim", None)  # an attribute read is cheaper than np.ndim on the hot path
    return (np.ndim(q) if ndim is None else ndim) == 2


class Robot:
    """Free-floating space manipulator of the paper's Section 2.

    Parameters
    ----------
    params
        Physical parameters; the defaults of :func:`spacemanip.load_params` when None.
    backend
        ``"auto"`` (compiled C, or the serialized functions where no compiler
        exists), ``"compiled"`` or ``"serialized"``.

    Notes
    -----
    ``q = [r (3), base quaternion (w, x, y, z), θ1, d, φ (, ψ)]``,
    ``z = [ṙ (3, inertial), ḋ, ω0 (3, base frame), θ̇1, φ̇ (, ψ̇)]`` (Eq. 1) and
    ``u = [τ0 (3, base frame), τ1, f2]``; ψ is the roll hinge of a two-axis
    compliance (``compliance.axes`` = 2), whose sizes ``nq``, ``nz`` the
    manifest gives.  τ0 is an external torque on the base (thrusters; wheel
    momentum is not modelled).

    Examples
    --------
    >>> import numpy as np
    >>> from spacemanip import Robot
    >>> robot = Robot()
    >>> q, z = robot.rest_configuration, np.zeros(robot.nz)
    >>> zdot = robot.forward_dynamics(q, z, np.array([0, 0, 0, 0.1, 2.0]))  # τ1 = 0.1 N m, f2 = 2 N
    >>> round(float(zdot[3]), 4)  # the linear joint's acceleration, m/s²
    0.6013
    >>> robot.mass_matrix(np.tile(q, (4, 1))).shape  # any method takes a batch
    (4, 9, 9)
    """

    def __init__(self, params: Params | None = None, backend: str = "auto"):
        self.params = params if params is not None else load_params()
        self.backend = resolve_backend(backend)
        self.variant = variant(self.params.compliance.axes)
        self.nq, self.nz = self.variant.nq, self.variant.nz
        self._w = self.variant.quaternion.start  # the base quaternion's first entry in q
        self.p = self.params.vector(list(self.variant.parameters))
        self._functions: dict[str, GeneratedFunction] = {}

    def __repr__(self) -> str:
        p = self.params
        masses = ", ".join(f"{m:g}" for m in (p.main_body.mass, p.link1.mass, p.link2.mass, p.end_effector.mass))
        geometry = "aligned geometry" if self.aligned_geometry else "general geometry"
        axes = "" if self.variant.axes == 1 else f", {self.variant.axes}-axis compliance"
        return f"Robot({self.backend}, masses [{masses}] kg, {geometry}{axes})"

    @cached_property
    def aligned_geometry(self) -> bool:
        """Whether the parameters have the paper's aligned geometry (``derive.closed_loop.ALIGNED_GEOMETRY``).

        The closed loop then runs the generated functions specialized to it (the same numbers, fewer operations).
        """
        return self.variant.closed_loop and all(self.p[i] == v for i, v in manifest()["aligned_geometry"])

    def function(self, name: str) -> GeneratedFunction:
        """The generated function ``name``, loaded once.

        Safe to share between threads, and so is the :class:`Robot`: a
        generated function gives each thread its own buffers.

        Parameters
        ----------
        name
            As ``generated/MANIFEST.json`` lists it (the one-axis name: the variant's suffix is added here).
        """
        f = self._functions.get(name)
        if f is None:
            own = self.variant.function(name)
            has_p = any(n == "p" for n, _ in manifest()["functions"][own]["inputs"])
            f = self._functions.setdefault(name, load_function(own, self.backend, {"p": self.p} if has_p else None))
        return f

    def _eval(self, name: str, *args: np.ndarray) -> tuple[np.ndarray, ...]:
        f = self._functions.get(name) or self.function(name)
        q = args[0]
        if _is_batch(q):
            _check_quaternions(np.asarray(q), self.nq, self._w)
            return f.batch(*args)
        _check_quaternion(q, self.nq, self._w)
        return f(*args)

    def _zeros_like_batch(self, q: np.ndarray, size: int) -> np.ndarray:
        return np.zeros((len(q), size)) if _is_batch(q) else _ZEROS[size]

    # ------------------------------------------------------------ Eq. (2)
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) of Eq. (2), nz×nz, symmetric positive definite."""
        return self._eval("mass_matrix", q)[0]

    def generalized_momentum(self, q: np.ndarray, z: np.ndarray) -> np.ndarray:
        """L = M(q) z, Eq. (2)."""
        return self._eval("generalized_momentum", q, z)[0]

    def bias(self, q: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Coriolis and gyroscopic terms h(q, z) of Eqs. (3)–(7)."""
        return self._eval("bias", q, z)[0]

    # ---------------------------------------------------------- Eqs. (3)–(7)
    def generalized_force(
        self, q: np.ndarray, z: np.ndarray, u: np.ndarray, f_ee: np.ndarray | None = None
    ) -> np.ndarray:
        """Q: inputs, the compliance torque τ3, the end stops and the end-effector wrench mapped on z."""
        return self._eval("generalized_force", q, z, u, self._wrench(q, f_ee))[0]

    def forward_dynamics(
        self, q: np.ndarray, z: np.ndarray, u: np.ndarray, f_ee: np.ndarray | None = None
    ) -> np.ndarray:
        """ż from M ż + h = Q, Eqs. (3)–(7) without contact constraint.

        ``f_ee`` is a force (3) or a force and torque (6) on the end effector
        at its contact point, inertial frame.  ``Q`` carries the joints' end
        stops (:meth:`end_stops`), which act only past a joint's travel.
        """
        return self._eval("forward_dynamics", q, z, u, self._wrench(q, f_ee))[0]

    def constrained_dynamics(
        self, q: np.ndarray, z: np.ndarray, u: np.ndarray, a_ref: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """ż and the multipliers [λr, λθ] of Eqs. (3)–(7) with the end effector held.

        The contact point's inertial acceleration and the end effector's angular
        acceleration are set to ``a_ref`` (zero by default; a drift-stabilizing
        term in simulation).  λr, λθ are the force and torque the constraint
        applies to the end effector, in the end effector's frame as in the paper.
        """
        a = self._zeros_like_batch(q, 6) if a_ref is None else a_ref
        zdot, lam = self._eval("constrained_dynamics", q, z, u, a)
        return zdot, lam

    def _wrench(self, q: np.ndarray, f_ee: np.ndarray | None) -> np.ndarray:
        if f_ee is None:
            return self._zeros_like_batch(q, 6)
        f = np.asarray(f_ee, dtype=float)
        if f.shape[-1] == 3:
            f = np.concatenate([f, np.zeros((*f.shape[:-1], 3))], axis=-1)
        return f

    # -------------------------------------------------------------- kinematics
    def qdot(self, q: np.ndarray, z: np.ndarray) -> np.ndarray:
        """q̇ from z (quaternion rate ½ q ⊗ ω0)."""
        return self._eval("qdot", q, z)[0]

    def ee_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Contact point position (inertial) and the end effector's rotation A_{-1,3}."""
        pos, rot = self._eval("ee_pose", q)
        return pos, rot

    def ee_jacobian(self, q: np.ndarray) -> np.ndarray:
        """6×nz: [contact-point velocity; end-effector angular velocity] (inertial) = J z."""
        return self._eval("ee_jacobian", q)[0]

    def ee_bias_acceleration(self, q: np.ndarray, z: np.ndarray) -> np.ndarray:
        """J̇ z, the end-effector acceleration at ż = 0 (inertial)."""
        return self._eval("ee_bias_acceleration", q, z)[0]

    # --------------------------------------------------- Eqs. (10), (13)
    def force_loop_reduction(self, q: np.ndarray, z: np.ndarray, zdot: np.ndarray) -> tuple[np.ndarray, ...]:
        """Eq. (10): ``K44 θ̈1 + h1 = τ1 + Jᵀ ṗ0`` — returns K44, h1 (the rest of the row) and J (3).

        J is the contact point's inertial velocity per θ̇1.  The paper's minus
        sign counts ṗ0 as the force on the surface; here it is the force on the robot.
        """
        K44, h1, J = self._eval("force_loop_reduction", q, z, zdot)
        return K44[..., 0], h1[..., 0], J

    def attitude_loop_reduction(self, q: np.ndarray, z: np.ndarray, zdot: np.ndarray) -> tuple[np.ndarray, ...]:
        """Eq. (13): ``K33 ω̇0 + h2 = τ0 + push_map F`` — returns K33 (3×3), h2 (3), push_map (3×3).

        ``push_map F`` is the moment, in the base frame, of a force F (inertial)
        on the end effector about the base's centre of mass.
        """
        return self._eval("attitude_loop_reduction", q, z, zdot)

    # ------------------------------------------------------ invariants
    def system_momentum(self, q: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linear and angular momentum (about the inertial origin) of the whole system, inertial."""
        P, H = self._eval("system_momentum", q, z)
        return P, H

    def kinetic_energy(self, q: np.ndarray, z: np.ndarray) -> np.ndarray:
        """½ Σ (m v·v + ω·J ω) over the four bodies."""
        return self._eval("kinetic_energy", q, z)[0][..., 0]

    def total_energy(self, q: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Kinetic energy plus the energy stored in the compliance spring and the end stops."""
        return self._eval("total_energy", q, z)[0][..., 0]

    def end_stops(self, q: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The joints' end stops (``derive.end_stops``): generalized force Q (nz), stored energy, dissipated power,
        and each joint's depth past its travel ``[θ1, d, φ (, ψ)]`` (positive past the upper end, negative past the
        lower).
        """
        Q, energy, power, depth = self._eval("end_stops", q, z)
        return Q, energy[..., 0], power[..., 0], depth

    # --------------------------------------------------------------- states
    @cached_property
    def rest_configuration(self) -> np.ndarray:
        """q with the base at the origin, level, joints at zero, the linear joint mid-stroke, the hinges at rest."""
        v, p = self.variant, self.params
        q = np.zeros(v.nq)
        q[v.q_index("qw")] = 1.0
        q[v.q_index("d")] = float(np.mean(p.link2.stroke))
        q[v.q_index("phi")] = p.compliance.rest_angle
        if "psi" in v.coordinates:
            q[v.q_index("psi")] = p.roll.rest_angle
        return q
