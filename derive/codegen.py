"""Turn the symbolic model into CasADi functions, C sources and a manifest.

``python -m derive`` (``make derive``) calls :func:`write_generated`.  The
output is deterministic: the same ``derive/`` sources give the same bytes.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import sympy as sp

from derive import layouts
from derive.closed_loop import aligned_entries, attitude_error, build_closed_loop
from derive.dynamics import Dynamics, bias, build_dynamics
from derive.end_stops import end_stops, joint_stops
from derive.lanes import lanes_file
from derive.linear_algebra import cholesky_solve
from derive.model import Model, build_model
from derive.symbols import AXES, COORDINATES, INPUTS, PARAMETER_LAYOUT, VELOCITIES, make_symbols, variant_layouts
from derive.to_casadi import SympyToSX, named_function, unpack

DERIVE_DIR = Path(__file__).resolve().parent
LIBRARY = "spacemanip_model"
# The model's C files: the compiler's cost grows faster than a file's size, and two cores build two at once.
TRANSLATION_UNITS = 4


def factor_attitude(M, h, Jee, R0, total_mass, q, z) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``M``, ``h`` and ``Jee`` with the base's attitude factored out: the same values, about 40 % fewer operations.

    The base's attitude ``R0`` only turns its translational velocity ``ṙ``
    (inertial) into the base frame, where every body's velocity is built
    (frame invariance).  So with ``M°, h°, J°`` evaluated at a level base
    (quaternion (1, 0, 0, 0), and ``ṙ`` = 0, on which ``h`` does not depend):
    ``M = [[m I, R0 M°_rx], [·ᵀ, M°_xx]]``, ``h = [R0 h°_r; h°_x]`` and
    ``Jee = [[I, R0 J°_vx], [0, R0 J°_ωx]]`` (``x``: the other six
    velocities), with ``m`` the total mass.  Left to the expressions, ``Σ mᵢ
    Rᵢ Rᵢᵀ`` alone costs 278 operations to come out as ``m I``.  Only the
    upper triangle of ``M`` is computed; the lower one mirrors it.
    """
    level = ca.vertcat(q[0:3], ca.DM([1.0, 0.0, 0.0, 0.0]), q[7:])
    M_lvl, J_lvl = (ca.substitute(e, q, level) for e in (M, Jee))
    h_lvl = ca.substitute(h, ca.vertcat(q, z), ca.vertcat(level, ca.DM.zeros(3), z[3:]))
    M_rx = R0 @ M_lvl[0:3, 3:]
    n = z.numel()
    M_out = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            if j >= 3:
                M_out[i, j] = M_out[j, i] = M_rx[i, j - 3] if i < 3 else M_lvl[i, j]
            elif i == j:
                M_out[i, i] = total_mass
    h_out = ca.vertcat(R0 @ h_lvl[0:3], h_lvl[3:])
    J_out = ca.blockcat([[ca.SX.eye(3), R0 @ J_lvl[0:3, 3:]], [ca.SX(3, 3), R0 @ J_lvl[3:6, 3:]]])
    return M_out, h_out, J_out


@dataclass(frozen=True)
class Signature:
    """Names and shapes of one generated function's inputs and outputs."""

    inputs: tuple[tuple[str, tuple[int, int]], ...]
    outputs: tuple[tuple[str, tuple[int, int]], ...]


#: The model's variants (``compliance.axes``) and the suffix of their functions' names: the paper's one-axis
#: model keeps the plain names (and its bytes); the two-axis gimbal's model functions carry ``_axes2``.
VARIANT_SUFFIX = {1: "", 2: "_axes2"}
#: What each variant's closed loop is derived with beyond the compliant contact, the controller and the
#: simulator table: the rigid contact's model (derive/rigid.py) and the SIMD lanes' forms (derive/lanes.py).
#: Every part is derived for both variants.
PARTS = {1: {"rigid": True, "lanes": True}, 2: {"rigid": True, "lanes": True}}
#: Functions that do not depend on the compliance's variant (one copy serves both).
SHARED_FUNCTIONS = ("attitude_error",)


def build_functions(m: Model, d: Dynamics) -> list[ca.Function]:
    """The exported functions, in a fixed order, named with their variant's suffix (:data:`VARIANT_SUFFIX`).

    Inputs are among ``q`` (10, 11 for two axes), ``z`` (9, 10), ``u`` (5: τ0 in the base frame, τ1,
    f2), ``f_ee`` (6: force and torque on the end effector at its contact point,
    inertial), ``a_ref`` (6: the contact point's inertial acceleration and the
    end effector's angular acceleration that the constraint imposes) and ``p``.
    """
    s = m.s
    layout = variant_layouts(s.axes)[2]
    q = ca.SX.sym("q", s.q.rows)
    z = ca.SX.sym("z", s.z.rows)
    u = ca.SX.sym("u", len(INPUTS))
    p = ca.SX.sym("p", s.p.rows)
    f_ee = ca.SX.sym("f_ee", 6)
    quat = ca.SX.sym("quat", 4)
    a_ref = ca.SX.sym("a_ref", 6)
    leaves = {**dict(zip(s.q, ca.vertsplit(q))), **dict(zip(s.z, ca.vertsplit(z)))}
    leaves.update(zip(s.u, ca.vertsplit(u)))
    leaves.update(zip(s.p, ca.vertsplit(p)))
    sx = SympyToSX(leaves)

    qd = sx(m.qdot)

    def rate_of(e: ca.SX) -> ca.SX:
        return ca.jtimes(e, q, qd)  # forward-mode AD: (∂e/∂q) q̇

    V = {i: sx(v) for i, v in m.body_velocity.items()}
    W = {i: sx(w) for i, w in m.body_rate.items()}
    h = bias(V, W, {i: sx(x) for i, x in d.mass.items()}, {i: sx(x) for i, x in d.inertia.items()}, z, rate_of)
    R0 = sx(m.body_rotation[0])
    total_mass = sum(sx(x) for x in d.mass.values())
    M, h, Jee = factor_attitude(sx(m.mass_matrix), h, sx(m.ee_jacobian), R0, total_mass, q, z)
    Jdz = rate_of(Jee @ z)
    Q_stops, U_stops, stop_power, stop_depth = end_stops(q, z, unpack(layout, p), s.axes)
    Q = sx(d.generalized_force) + Q_stops
    T = sx(d.kinetic_energy)
    U_spring = sx(d.spring_energy) + U_stops
    rot3 = sx(m.body_rotation[3])

    def accelerations(Q_ext: ca.SX) -> ca.SX:
        return cholesky_solve(M, Q - h + Q_ext)

    Q_ext = ca.SX.sym("Q_ext", z.numel())
    zdot = accelerations(Jee.T @ f_ee)

    # Constrained dynamics: M ż = Q − h + Jeeᵀ λ, Jee ż + J̇ee z = a_ref.
    Y = cholesky_solve(M, ca.horzcat(Jee.T, Q - h))
    S = Jee @ Y[:, :6]
    lam_inertial = cholesky_solve(S, a_ref - Jdz - Jee @ Y[:, 6])
    zdot_c = Y[:, 6] + Y[:, :6] @ lam_inertial
    R3 = ca.diagcat(rot3, rot3)
    lam_frame3 = R3.T @ lam_inertial  # [λr; λθ] in the end-effector frame, as in Eqs. (3)–(7)

    # Eqs. (10) and (13): the rotary joint's row and the base's rotational rows of
    # M ż + h = Q + Jeeᵀ λ, with the contact force λ = ṗ0 (Eq. 3: the only external force).
    zd = ca.SX.sym("zdot", z.numel())
    K44 = M[7, 7]
    h1 = M[7, :] @ zd - K44 * zd[7] + h[7]
    J_rot = Jee[:3, 7]
    K33 = M[4:7, 4:7]
    h2 = M[4:7, :] @ zd - K33 @ zd[4:7] + h[4:7]
    push_map = Jee[:3, 4:7].T  # (r̃0ᵀ A0−1 + A10ᵀ Jᵀ): the contact force's moment about the base's centre of mass

    suffix = VARIANT_SUFFIX[s.axes]

    def F(name: str, ins, outs) -> ca.Function:
        return named_function(name if name in SHARED_FUNCTIONS else name + suffix, ins, outs)

    Iq, Iz, Iu, Ip = ("q", q), ("z", z), ("u", u), ("p", p)
    return [
        F("mass_matrix", [Iq, Ip], [("M", M)]),
        F("bias", [Iq, Iz, Ip], [("h", h)]),
        F("generalized_momentum", [Iq, Iz, Ip], [("L", M @ z)]),
        F("generalized_force", [Iq, Iz, Iu, ("f_ee", f_ee), Ip], [("Q", Q + Jee.T @ f_ee)]),
        F("forward_dynamics", [Iq, Iz, Iu, ("f_ee", f_ee), Ip], [("zdot", zdot)]),
        # The same with the external force already generalized (Jeeᵀ f_ee, by whoever had Jee at hand).
        F("generalized_forward_dynamics", [Iq, Iz, Iu, ("Q_ext", Q_ext), Ip], [("zdot", accelerations(Q_ext))]),
        F("constrained_dynamics", [Iq, Iz, Iu, ("a_ref", a_ref), Ip], [("zdot", zdot_c), ("lam", lam_frame3)]),
        F("qdot", [Iq, Iz], [("qdot", qd)]),
        F("system_momentum", [Iq, Iz, Ip], [("P", sx(d.linear_momentum)), ("H", sx(d.angular_momentum))]),
        F("kinetic_energy", [Iq, Iz, Ip], [("T", T)]),
        F("total_energy", [Iq, Iz, Ip], [("E", T + U_spring)]),
        F(
            "end_stops",
            [Iq, Iz, Ip],
            [("Q", Q_stops), ("energy", U_stops), ("dissipation", stop_power), ("depth", stop_depth)],
        ),
        F("ee_pose", [Iq, Ip], [("position", sx(m.contact_position)), ("rotation", rot3)]),
        F("ee_jacobian", [Iq, Ip], [("J", Jee)]),
        F("ee_bias_acceleration", [Iq, Iz, Ip], [("Jdot_z", Jdz)]),
        F("base_rotation", [Iq, Ip], [("A", R0)]),  # A_{-1,0}: base-frame to inertial
        F("attitude_error", [("quat", quat)], [("theta", attitude_error(quat))]),
        F("force_loop_reduction", [Iq, Iz, ("zdot", zd), Ip], [("K44", K44), ("h1", h1), ("J", J_rot)]),
        F("attitude_loop_reduction", [Iq, Iz, ("zdot", zd), Ip], [("K33", K33), ("h2", h2), ("push_map", push_map)]),
    ]


def signature(f: ca.Function) -> Signature:
    """The names and shapes of ``f``'s inputs and outputs."""
    ins = tuple((f.name_in(i), tuple(f.size_in(i))) for i in range(f.n_in()))
    outs = tuple((f.name_out(i), tuple(f.size_out(i))) for i in range(f.n_out()))
    return Signature(inputs=ins, outputs=outs)


def batch_wrapper(f: ca.Function) -> str:
    """C source of ``<name>_batch``: one call evaluates ``f`` at ``n`` states.

    Argument and result ``k`` of state ``j`` start at ``arg[k] + j*arg_stride[k]``;
    a stride of 0 shares an input (the parameters) across the batch.  ``a`` and ``r`` are
    ``sz_arg``/``sz_res`` long: an MX function's nested calls use the room past its own arguments.
    """
    name = f.name()
    return f"""
CASADI_SYMBOL_EXPORT int {name}_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride,
    casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w) {{
  const casadi_real* a[{f.sz_arg()}];
  casadi_real* r[{f.sz_res()}];
  casadi_int j, k;
  for (j = 0; j < n; ++j) {{
    for (k = 0; k < {f.n_in()}; ++k) a[k] = arg[k] + j * arg_stride[k];
    for (k = 0; k < {f.n_out()}; ++k) r[k] = res[k] + j * res_stride[k];
    if ({name}(a, r, iw, w, 0)) return 1;
  }}
  return 0;
}}
"""


def operations(f: ca.Function) -> int:
    """Scalar operations per call, as the generated code runs them.

    An SX function: its instructions.  An MX function: each elementwise
    operation at its number of entries, each call of a generated function at
    that function's operations, and a short-circuited ``if_else`` (a
    ``Switch``) at its largest case: the contact's, where the foot touches.
    """
    if f.class_name() == "Switch":
        return max(operations(g) for g in f.find_functions(1))
    if not f.is_a("MXFunction"):
        return int(f.n_instructions())
    skip = (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_PARAMETER, ca.OP_CONST)
    total = 0
    for k in range(f.n_instructions()):
        if f.instruction_id(k) in skip:
            continue
        node = f.instruction_MX(k)
        total += operations(node.which_function()) if node.is_call() else int(node.nnz())
    return total


def translation_units(functions: list[ca.Function], parts: int = TRANSLATION_UNITS) -> list[list[ca.Function]]:
    """``functions`` dealt into ``parts`` groups of about equal operations, for C files that compile in parallel.

    Functions that call a common function (an MX function's SX pieces) stay
    in one group, so that no piece is compiled twice; the groups are filled
    largest first, each into the lightest so far, and keep the functions'
    order inside (the same input gives the same files).
    """
    names = {f.name(): f for f in functions}
    owner: dict[str, str] = {}

    def root(name: str) -> str:
        while owner.get(name, name) != name:
            name = owner[name]
        return name

    for f in functions:
        for g in f.find_functions():
            a, b = root(f.name()), root(g.name())
            if a != b:
                owner[max(a, b)] = min(a, b)
    groups: dict[str, list[str]] = {}
    for f in functions:
        groups.setdefault(root(f.name()), []).append(f.name())
    cost = {r: sum(operations(names[n]) for n in members) for r, members in groups.items()}
    bins: list[list[str]] = [[] for _ in range(parts)]
    load = [0] * parts
    for r in sorted(groups, key=lambda r: (-cost[r], r)):
        i = load.index(min(load))
        bins[i] += groups[r]
        load[i] += cost[r]
    order = {f.name(): k for k, f in enumerate(functions)}
    return [[names[n] for n in sorted(b, key=order.__getitem__)] for b in bins if b]


def write_translation_units(folder: Path, parts: list[list[ca.Function]]) -> list[str]:
    """Write each group of functions as ``<LIBRARY>_<i>.c`` and ``.h``, and ``<LIBRARY>.h`` including them all.

    Each C file is CasADi's code for its group (its internal symbols carry
    the file's name as their prefix, so the files link together) with the
    batch wrappers of its functions appended; returns the C files' names.
    """
    options = {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"}
    names = []
    cwd = os.getcwd()
    try:
        os.chdir(folder)
        for i, group in enumerate(parts):
            cg = ca.CodeGenerator(f"{LIBRARY}_{i}.c", options)
            for f in group:
                cg.add(f)
            cg.generate()
            names.append(f"{LIBRARY}_{i}.c")
    finally:
        os.chdir(cwd)
    batch_decl = (
        "int {}_batch(casadi_int n, const casadi_real** arg, const casadi_int* arg_stride, "
        "casadi_real** res, const casadi_int* res_stride, casadi_int* iw, casadi_real* w);\n"
    )
    for name, group in zip(names, parts):
        with open(folder / name, "a", encoding="utf-8") as src:
            src.write("\n/* Batch evaluation, written by derive/codegen.py. */\n")
            for f in group:
                src.write(batch_wrapper(f))
    guard = f"{LIBRARY.upper()}_H"
    umbrella = [
        f"/* Written by derive/codegen.py (make derive): the generated functions, in {len(names)} C files that",
        "   compile in parallel, and their batch forms. Do not edit. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        *(f'#include "{n[:-2]}.h"' for n in names),
        "",
        *(batch_decl.format(f.name()).rstrip("\n") for group in parts for f in group),
        f"#endif /* {guard} */",
        "",
    ]
    (folder / f"{LIBRARY}.h").write_text("\n".join(umbrella), encoding="utf-8")
    return names


def derive_sha256() -> str:
    """Hash of ``derive/``'s Python sources, in a fixed order."""
    digest = hashlib.sha256()
    for path in sorted(DERIVE_DIR.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def write_generated(out_dir: Path) -> dict:
    """Derive the model and write C sources, serialized functions and ``MANIFEST.json``.

    Files are written to a temporary folder and moved into place only when
    all of them exist, so a failure leaves ``out_dir`` as it was.
    """
    t0 = time.perf_counter()
    model = build_model()
    dyn = build_dynamics(model)
    t_sympy = time.perf_counter() - t0
    functions = build_functions(model, dyn)
    functions += build_closed_loop({f.name(): f for f in functions}, PARAMETER_LAYOUT)
    # The two-axis gimbal's model and its closed loop, compliant and rigid, with the parts derived for it (PARTS).
    t1 = time.perf_counter()
    gimbal = build_model(make_symbols(2))
    t_sympy += time.perf_counter() - t1
    variant2 = [f for f in build_functions(gimbal, build_dynamics(gimbal)) if f.name() not in SHARED_FUNCTIONS]
    functions += variant2
    plain = {f.name().removesuffix(VARIANT_SUFFIX[2]): f for f in variant2}
    functions += build_closed_loop(plain, variant_layouts(2)[2], VARIANT_SUFFIX[2], **PARTS[2], axes=2)
    t_casadi = time.perf_counter() - t0 - t_sympy

    out_dir = Path(out_dir)
    tmp = out_dir.with_name(out_dir.name + ".tmp")
    if tmp.exists():
        for f in tmp.iterdir():
            f.unlink()
    tmp.mkdir(parents=True, exist_ok=True)

    lanes = [f for f in functions if "_lanes" in f.name()]
    functions = [f for f in functions if f not in lanes]
    parts = translation_units(functions)
    sources = write_translation_units(tmp, parts)
    for f in functions:
        (tmp / f"{f.name()}.casadi").write_text(f.serialize(), encoding="utf-8")
    lanes_sources = []
    for axes in AXES:  # one file a variant: they compile in parallel, and the paper's keeps its bytes
        suffix = VARIANT_SUFFIX[axes]
        mine = [f for f in lanes if f.name().endswith("_aligned" + suffix)]
        if mine:
            lanes_sources.append(f"{LIBRARY}_lanes{suffix}.c")
            (tmp / lanes_sources[-1]).write_text(lanes_file(mine), encoding="utf-8")
    loop = [
        f
        for f in functions
        if f.name().startswith(("closed_loop_", "contact_update", "table_", "rigid_", "paper_control"))
    ]
    variant_names = {axes: VARIANT_SUFFIX[axes] for axes in AXES if axes != 1}
    renamed = {  # the drivers call a variant's loop and lanes functions by the paper's names
        axes: [f.name().removesuffix(suffix) for f in loop + lanes if f.name().endswith(suffix)]
        for axes, suffix in variant_names.items()
    }
    header = layouts.c_header(
        max(f.sz_arg() for f in loop), max(f.sz_res() for f in loop), [f.name() for f in lanes], renamed
    )
    (tmp / "closed_loop_layout.h").write_text(header, encoding="utf-8")

    files = sorted(p.name for p in tmp.iterdir())
    manifest = {
        "derive_sha256": derive_sha256(),
        "library": LIBRARY,
        # The C files the model compiles from, each its own translation unit (compiled in parallel), and their header.
        "sources": [*sources, *lanes_sources],
        "headers": sorted(p.name for p in tmp.glob(f"{LIBRARY}*.h")),
        "casadi_version": ca.__version__,
        "sympy_version": sp.__version__,
        "coordinates": list(COORDINATES),
        "velocities": list(VELOCITIES),
        "inputs": list(INPUTS),
        "parameters": [{"name": n, "size": k} for n, k in PARAMETER_LAYOUT],
        # Each compliance variant's vectors and where its model functions are (the top-level entries are axes 1's).
        "variants": {
            str(axes): {
                "coordinates": list(variant_layouts(axes)[0]),
                "velocities": list(variant_layouts(axes)[1]),
                "parameters": [{"name": n, "size": k} for n, k in variant_layouts(axes)[2]],
                "suffix": VARIANT_SUFFIX[axes],
                "joint_stops": [list(j) for j in joint_stops(axes)],
                "state": [[name, n] for name, n in layouts.state_layout(axes)],
                "closed_loop": True,
                "parts": PARTS[axes],
                "rigid_mode": [[name, n] for name, n in layouts.rigid_mode_layout(axes)],
                "rigid": [[name, n] for name, n in layouts.rigid_layout(axes)],
            }
            for axes in AXES
        },
        "aligned_geometry": [[i, v] for i, v in aligned_entries(PARAMETER_LAYOUT)],
        "closed_loop": layouts.manifest_entry(),
        "functions": {
            f.name(): {
                "inputs": [[n, list(sh)] for n, sh in signature(f).inputs],
                "outputs": [[n, list(sh)] for n, sh in signature(f).outputs],
                "instructions": operations(f),
            }
            for f in functions + lanes
        },
        "files": {name: hashlib.sha256((tmp / name).read_bytes()).hexdigest() for name in files},
    }
    (tmp / "MANIFEST.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n", encoding="utf-8")

    out_dir.mkdir(parents=True, exist_ok=True)
    for old in out_dir.iterdir():
        if old.is_file():
            old.unlink()
    for new in tmp.iterdir():
        new.replace(out_dir / new.name)
    tmp.rmdir()
    return {"seconds_sympy": t_sympy, "seconds_casadi": t_casadi, "seconds": time.perf_counter() - t0}
