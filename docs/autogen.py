"""Pages written at build time from what the code holds, so that no slice, key or bound is retyped in the docs.

- ``notation.md``: the paper's symbols beside the layout slices of ``generated/MANIFEST.json``, the
  :class:`spacemanip.Result` attribute that holds each and its unit (the time series' own units); each
  named attribute is checked against its slice on a short run, so the table cannot drift from the code.
- ``keys.md``: every scenario, robot and gain key (:func:`spacemanip.config.keys.key_reference`).
- ``equations.md``: the paper's equations, each with its generated functions and its tests, both checked to exist.
- ``bench.md``: ``make bench``'s last committed table (``docs/performance/bench.md``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spacemanip import Scenario, simulate
from spacemanip.config.keys import GROUPS, key_reference
from spacemanip.model.layout import manifest

# The paper's symbol of each block of a vector, by the names the manifest gives its entries: (symbol, meaning,
# the vector's names in that block, a named Result attribute equal to the slice or None).
NOTATION = {
    "coordinates": (
        "q",
        [
            ("$r_0$", "main body's position, inertial frame", ["x", "y", "z"], "base_position"),
            ("$A_{0-1}$", "main body's attitude, a quaternion (w, x, y, z)", ["qw", "qx", "qy", "qz"], "base_attitude"),
            ("$\\theta_1$", "rotary joint", ["theta1"], None),
            ("$d$", "linear joint's extension ($r_1$ along its axis)", ["d"], None),
            ("$\\phi$", "passive compliance hinge", ["phi"], None),
        ],
    ),
    "velocities": (
        "z",
        [
            ("$\\dot r_{-1}$", "main body's velocity, inertial frame (Eq. 1)", ["vx", "vy", "vz"], None),
            ("$\\dot r_1$", "linear joint's rate (Eq. 1)", ["d_dot"], None),
            ("$\\omega_{0-1}$", "main body's angular velocity, its own frame (Eq. 1)", ["wx", "wy", "wz"], None),
            ("$\\omega_{10}$", "rotary joint's rate (Eq. 1)", ["theta1_dot"], None),
            ("$\\omega_{32}$", "compliance hinge's rate (Eq. 1)", ["phi_dot"], None),
        ],
    ),
    "inputs": (
        "commands",
        [
            ("$\\tau_0$", "torque on the main body (attitude actuator, Eq. 4)", ["tau0_x", "tau0_y", "tau0_z"], None),
            ("$\\tau_1$", "rotary joint's torque (Eqs. 5, 9)", ["tau1"], None),
            ("$f_2$", "linear joint's force (Eqs. 6, 8)", ["f2"], None),
        ],
    ),
}


def _slice(names: list[str], block: list[str]) -> slice:
    start = names.index(block[0])
    if names[start : start + len(block)] != block:
        raise ValueError(f"MANIFEST.json: {block} are not consecutive in {names}")
    return slice(start, start + len(block))


def notation_table() -> str:
    """The notation table (Markdown), checked against a short run."""
    m = manifest()
    run = simulate(Scenario.paper(), duration=0.05)
    column_units = run.to_dataframe().attrs["units"]  # the saved series' columns: q's and z's named by the manifest
    units = dict.fromkeys(("q", "z", "commands", "force"), column_units)
    lines = [
        "| paper | meaning | `MANIFEST.json` | `Result` attribute | unit |",
        "|---|---|---|---|---|",
    ]
    for key, (attr, blocks) in NOTATION.items():
        names = m[key]
        for symbol, meaning, block, named in blocks:
            sl = _slice(names, block)
            where = f"`{key}[{sl.start}:{sl.stop}]`" if len(block) > 1 else f"`{key}[{sl.start}]`"
            held = f"`{attr}[:, {sl.start}:{sl.stop}]`" if len(block) > 1 else f"`{attr}[:, {sl.start}]`"
            if named is not None:
                if not np.array_equal(getattr(run, named), getattr(run, attr)[:, sl]):
                    raise ValueError(f"Result.{named} is not Result.{attr}[:, {sl.start}:{sl.stop}]")
                held += f", `{named}`"
            unit = sorted({units[attr][n] for n in block})
            lines.append(f"| {symbol} | {meaning} | {where} | {held} | {', '.join(unit) or '—'} |")
    lines += [
        "| $F_s$ | the push on the surface: normal (into it), along the fall line | — | `force[:, 0]`, `force[:, 1]` "
        f"| {units['force']['force_normal']} |",
        "| $F_s^d$ | desired push | — | `scenario.desired_force` | N |",
    ]
    params = ", ".join(f"`{p['name']}` ({p['size']})" for p in m["parameters"])
    lines += ["", f"The parameter vector of every generated function, in the manifest's order: {params}."]
    return "\n".join(lines) + "\n"


def keys_page() -> str:
    """Every key, one table per group (Markdown)."""
    out = []
    for group, file in GROUPS.items():
        out += [f"## {group}", "", f"`spacemanip/data/{file}`", "", "| key | default | unit | bound | reason |"]
        out.append("|---|---|---|---|---|")
        for k in key_reference(group):
            cells = [f"`{k.key}`", f"`{k.default}`", k.unit, k.bound, k.reason]
            out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        out.append("")
    return "\n".join(out)


ROOT = Path(__file__).resolve().parent.parent

# The paper's equations: (number, LaTeX, what it is, the generated functions that hold it, the tests that check it).
EQUATIONS = [
    (
        "1",
        r"z = [\dot{r}_{-1}^T \ \dot{r}_1^T \ \omega_{0-1}^T \ \omega_{10}^T \ \omega_{32}^T]^T",
        "the generalized velocities, in this order (the notation table gives each block's slice)",
        ["qdot"],
        ["test_kane.py::test_mass_matrix_and_forward_dynamics_agree"],
    ),
    (
        "2",
        r"L = H\{(\mathcal{L}_r + \mathcal{L}_R)M(\mathcal{L}_r^T + \mathcal{L}_R^T) + J\}H^T z",
        "the generalized momentum, in the paper's block form",
        ["generalized_momentum", "mass_matrix", "kinetic_energy"],
        [
            "test_dynamics.py::test_literal_equation_2_product_matches",
            "test_dynamics.py::test_momentum_is_gradient_of_kinetic_energy",
            "test_dynamics.py::test_linear_momentum_is_the_base_block_of_L",
        ],
    ),
    (
        "3–7",
        r"\dot{p}_0 = A_{3-1}^T \lambda_r, \quad \dots, \quad "
        r"\dot{l}_3 + \tilde{\omega}_3^T l_3 + \tilde{v}_{3r}^T \hat{p}_3 "
        r"= \tau_3 + \tilde{r}_3^T \lambda_r + \lambda_\theta",
        "the equations of motion with the end effector's constraint multipliers; "
        "solved as $M \\dot z = Q - h$ (free) or with $[\\lambda_r, \\lambda_\\theta]$ (held)",
        ["mass_matrix", "bias", "forward_dynamics", "constrained_dynamics", "system_momentum"],
        [
            "test_kane.py::test_mass_matrix_and_forward_dynamics_agree",
            "test_dynamics.py::test_free_flight_conserves_momentum_with_joint_inputs",
            "test_dynamics.py::test_energy_is_conserved_without_inputs_or_damping",
            "test_dynamics.py::test_external_wrench_changes_momentum_by_its_impulse",
            "test_dynamics.py::test_constrained_dynamics_meets_its_constraint_and_its_multipliers_are_the_force",
        ],
    ),
    (
        "8–9",
        r"f_2 = -K_{p_s}(F_s - F_s^d) - K_{i_s} \int (F_s - F_s^d)\,dt, \qquad "
        r"\tau_s^c = J^T \{ -K_{p_s}(F_s - F_s^d) - K_{i_s} \int (F_s - F_s^d)\,dt \}",
        "the force controller (PI on the measured push, through the Jacobian's transpose)",
        ["paper_control", "ee_jacobian"],
        [
            "test_dynamics.py::test_ee_jacobian_is_the_derivative_of_the_pose",
            "test_compiled_loop.py::test_the_compiled_and_the_python_controller_paths_give_the_same_trajectory",
            "test_closed_loop.py::test_paper_case_verdict",
        ],
    ),
    (
        "10",
        r"K_{44}\dot{\omega}_{10} + h_1 = \tau_1 - J^T \dot{p}_0",
        "the force loop's reduction",
        ["force_loop_reduction"],
        ["test_dynamics.py::test_reductions_of_equations_10_and_13"],
    ),
    (
        "11",
        r"K_{p_s}(F_s - F_s^d) + K_{i_s} \int (F_s - F_s^d)\,dt = 0",
        "its linearization: the force loop's model for the gains "
        "(`spacemanip.gain_design.loops.paper_force_plant`, $P = z^{-1}$)",
        [],
        [
            "test_gain_design.py::test_paper_force_model_margin_is_analytic",
            "test_control.py::test_default_force_loop_is_stable_from_1e2_to_1e6",
        ],
    ),
    (
        "12",
        r"\tau_b^c = K_{P\theta}(\theta_b^d - \theta_b) + K_{D\theta}(\dot{\theta}_b^d - \dot{\theta}_b)",
        "the attitude controller (PD on the attitude error's rotation vector)",
        ["paper_control", "attitude_error"],
        ["test_control.py::test_attitude_error_is_the_rotation_vector"],
    ),
    (
        "13",
        r"K_{33}\dot{\omega}_{0-1} + h_2 = t_0 + (\tilde{r}_0^T A_{0-1} + A_{10}^T J^T) F_s^d",
        "the attitude loop's reduction, the push's moment fed forward",
        ["attitude_loop_reduction"],
        ["test_dynamics.py::test_reductions_of_equations_10_and_13"],
    ),
    (
        "14",
        r"K_{33}\dot{\omega}_{0-1} "
        r"= K_{P\theta}(\theta_b^d - \theta_b) + K_{D\theta}(\dot{\theta}_b^d - \dot{\theta}_b)",
        "its linearization: the attitude loop's model "
        "(`spacemanip.gain_design.loops.paper_attitude_plant`, $1/(K_{33} s^2)$)",
        [],
        ["test_control.py::test_default_attitude_loop_is_stable_and_slower_than_the_force_loop"],
    ),
]


def equations_page() -> str:
    """Each equation with its generated functions and its tests, both checked to exist (Markdown)."""
    functions = manifest()["functions"]
    out = []
    for number, latex, what, generated, tests in EQUATIONS:
        for f in generated:
            if f not in functions:
                raise ValueError(f"Eq. ({number}): {f} is not a function of generated/MANIFEST.json")
        for t in tests:
            file, _, name = t.partition("::")
            if f"def {name}(" not in (ROOT / "tests" / file).read_text(encoding="utf-8"):
                raise ValueError(f"Eq. ({number}): no test {t}")
        out += [f"### Eq. ({number})", "", "$$", latex, "$$", "", f"{what[0].upper()}{what[1:]}.", ""]
        if generated:
            sizes = ", ".join(f"`{f}` ({functions[f]['instructions']:,} operations)" for f in generated)
            out += [f"Generated: {sizes}.", ""]
        out += ["Checked by: " + ", ".join(f"`tests/{t}`" for t in tests) + ".", ""]
    return "\n".join(out)


def write_all(folder: Path) -> None:
    """Write the generated pages into ``folder`` (the docs' untracked ``_autogen/``)."""
    folder.mkdir(exist_ok=True)
    bench = ROOT / "docs" / "performance" / "bench.md"  # make bench writes it; one run's is committed
    measured = bench.read_text(encoding="utf-8") if bench.is_file() else "No `make bench` output is committed yet.\n"
    pages = (
        ("notation.md", notation_table()),
        ("keys.md", keys_page()),
        ("equations.md", equations_page()),
        ("bench.md", measured),
    )
    for name, text in pages:
        path = folder / name
        if not path.exists() or path.read_text(encoding="utf-8") != text:  # unchanged: Sphinx rereads nothing
            path.write_text(text, encoding="utf-8")
