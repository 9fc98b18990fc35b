"""Every layout the generated code and its callers (the C drivers, the run time) share, written once.

``make derive`` writes them to ``generated/MANIFEST.json`` (read by
:mod:`spacemanip.layout`) and to ``generated/closed_loop_layout.h`` (included
by the drivers in ``spacemanip/native/``), so no layout is typed twice: a
vector's order, the event and status codes, the phase names and the
driver's thresholds all come from here.  The drivers' own struct (``sm_sim``:
set-up, records, interrupt flag, real-time pacing) is not: it is the run
time's, ``spacemanip/native/sm_sim.h``, checked against its ``ctypes`` face
at load.
"""

from __future__ import annotations

import math

from derive.end_stops import JOINT_STOPS, joint_stops
from derive.lanes import LANES
from derive.symbols import AXES, variant_layouts

N_RIM = 8  # points on the foot's rim: with 4, the centre line lands at once and the load jumps (1.27 F_d at 1e5 N/m)


def state_layout(axes: int = 1) -> tuple[tuple[str, int], ...]:
    """The closed loop's plant state ``x`` with ``axes`` compliance hinges (impulse: ∫ contact force dt)."""
    coordinates, velocities, _ = variant_layouts(axes)
    return (("q", len(coordinates)), ("z", len(velocities)), ("impulse", 3))


#: The closed loop's plant state ``x`` of the paper's one-axis model.
STATE_LAYOUT = state_layout(1)
#: Per rim point: its anchor (coordinates along the fall line and across the slope), touching and slipping
#: (0/1) and the path length it slid.
FRIC_LAYOUT = (("anchor", 2 * N_RIM), ("touching", N_RIM), ("slipping", N_RIM), ("slid", N_RIM))

SURFACE_LAYOUT = (
    ("normal", 3),  # outward unit normal, inertial
    ("fall_line", 3),  # unit tangent downhill, inertial
    ("lateral", 3),  # unit tangent across the slope
    ("offset", 1),  # normal · (a point of the plane)
    ("stiffness", 1),  # N/m per rim point
    ("damping", 1),  # Hunt–Crossley λ per rim point, N s/m²
    ("friction", 1),  # Coulomb μ
    ("tangential_stiffness", 1),  # N/m per rim point
    ("tangential_damping", 1),  # N s/m per rim point
    ("radius", 1),  # the sole's radius, m
)
CONTROL_LAYOUT = (
    ("normal_kp", 1),
    ("normal_ki", 1),
    ("tangential_kp", 1),
    ("tangential_ki", 1),
    ("normal_damping", 1),
    ("tangential_damping", 1),
    ("hold_linear_kp", 1),
    ("hold_linear_kd", 1),
    ("hold_rotary_kp", 1),
    ("hold_rotary_kd", 1),
    ("attitude_kp", 1),
    ("attitude_kd", 1),
    ("attitude_push_feedforward", 1),  # 0 or 1
    ("desired_force", 1),
    ("touchdown_force", 1),
    ("push_duration", 1),
    ("release_duration", 1),
    ("push_rise", 1),  # s the push's reference takes to rise from touchdown (0: a step)
    ("period", 1),  # the manipulator's period, s
    ("attitude_every", 1),  # manipulator periods per attitude period
    ("limits", 2),  # |τ1|, |f2| of the actuators
    ("base_torque_limit", 1),  # |τ0| per axis
    ("travel", 4),  # θ1's and d's travel: [θ1 lo, θ1 hi, d lo, d hi]
    ("travel_margin", 2),  # rotary (rad), linear (m): the push ends this far (plus the release's run) from an end
    ("release_travel", 1),  # m the base's recession under the release ramp adds to the linear joint's extension
)
CSTATE_LAYOUT = (
    ("phase", 1),  # index in PHASES
    ("touchdown_time", 1),
    ("hold", 2),  # θ1, d held outside force control
    ("integral", 2),  # ∫(Fs − Fd) dt: tangential, normal
    ("tau0", 3),  # the attitude command, held between attitude samples
    ("count", 1),  # manipulator samples so far
    ("push_length", 1),  # s the push lasts: push_duration, or shorter when the travel ran out
    ("exhausted", 1),  # why the push ended early: an index in EXHAUSTED
)
#: Arguments by which the linearization opens one loop of the controller: a command injected, a law left out.
LOOP_LAYOUT = (
    ("inject", 2),  # added to the normal push command w_n (N) and to the pitch torque τ0_y (N m)
    ("open", 2),  # 1 leaves out the normal PI (force loop opened) / the pitch PD (attitude loop opened)
)
PHASES = ("approach", "push", "release", "retract")
EXHAUSTED = ("", "rotary", "linear")  # why a push ended early, by the code in cstate's "exhausted"


def rigid_mode_layout(axes: int = 1) -> tuple[tuple[str, int], ...]:
    """The rigid contact's mode as the C driver hands it to ``derive/rigid.py``'s functions: which rows hold.

    One row per joint stop of the variant with ``axes`` compliance hinges (the gimbal's roll hinge has its own).
    """
    stops = len(joint_stops(axes))
    return (
        ("point", 3),  # the contact point, end-effector frame: a rim point (edge), the sole's centre (flat, free)
        ("rows", 9),  # the linear rows' directions T, row-major: I holds the point, [n; 0; 0] lets it slide
        ("forces", 9),  # the directions their multipliers push along, row-major: T, or n − μ s for a sliding normal
        ("active", 6 + stops),  # 0/1 per row: linear (3), angular (3), the variant's joint stops
        ("anchor", 3),  # where the contact point is held, inertial
        ("anchor_rotation", 9),  # the flat foot's held orientation, row-major
        ("stop_target", stops),  # the end each held stop holds its joint at
        ("angular", 9),  # the angular rows' axes A (rows A ω), row-major: I (flat), [a; n; l] (line: a and n held)
    )


def rigid_layout(axes: int = 1) -> tuple[tuple[str, int], ...]:
    """The rigid model's constants for the C driver: the rim points (end-effector frame), the surface's
    restitution, and per joint stop of the variant its travel, its stops' restitution and the speed under which
    a stop impact is plastic."""
    stops = len(joint_stops(axes))
    return (
        ("rim", 3 * N_RIM),  # row i: rim point i
        ("restitution", 1),
        ("travel", 2 * stops),  # [lo, hi] per joint
        ("stop_restitution", stops),
        ("stop_plastic", stops),
    )


#: The paper's variant's (the manifest's top level; each variant's are under its ``variants`` entry).
RIGID_MODE_LAYOUT = rigid_mode_layout(1)
RIGID_LAYOUT = rigid_layout(1)
RIGID_MODES = ("free", "edge", "flat", "line")  # the foot's contact: none, one rim point, the sole, two rim points
#: The rigid model's thresholds (m/s; impacts per step).
RIGID_THRESHOLDS = (
    ("stick_speed", 1e-6),  # a sliding contact slower than this sticks again
    ("bounce_speed", 5e-3),  # slower impacts are plastic; else a foot pushed at 3 N re-bounces every step (Zeno)
    ("events_per_step", 8),  # impacts located inside one step at most; a later one waits for the next step
)
BOUNCED = 256  # added to an event's detail: the impact bounced (rigid touchdowns and stop impacts)

#: The driver's event log: kind by code; the detail is a rim point, a phase, 2 j + (1 at the upper end) for
#: the stop of JOINT_STOPS[j], an EXHAUSTED code, or (rigid slip, stick, lift-off) an index in RIGID_MODES; the
#: value is a rigid impact's impulse (N s) or a stop impact's speed.
EVENT_KINDS = (
    "touchdown",
    "lift-off",
    "slip",
    "stick",
    "phase",
    "end stop",
    "end stop left",
    "exhausted",
    "flat",  # rigid: the sole lands flat
    "tip",  # rigid: a flat foot tips onto a rim point (detail)
)
#: The driver's return codes: 0 done, 1 a Python controller's turn, negative a failure.
STATUS = (
    ("DONE", 0, "done"),
    ("NEED_COMMAND", 1, "a Python controller's command is needed"),
    ("DIVERGED", -1, "state diverged"),
    ("TOO_DEEP", -2, "foot too deep into the surface"),
    ("BAD_COMMAND", -3, "controller command is not finite"),
    ("EVENTS_FULL", -4, "event buffer full"),
    ("EVAL_FAILED", -5, "evaluation of a generated function failed"),
    ("INTERRUPTED", -6, "interrupted"),
    # rigid: a jam, friction all but cancelling a sliding contact's normal compliance (n W (n − μ s) < 1 % of n W n)
    ("PAINLEVE", -7, "rigid contact: sliding with no consistent force (Painlevé's paradox; the compliant one has)"),
    # a caller's setup the driver refuses before any division or index uses it (Python checks it first)
    ("BAD_SETUP", -8, "setup out of range (per_ctrl or n_sub < 1, n_samples or max_events < 0, h_s not > 0)"),
)
#: Where a run stops meaning anything: |z| beyond this (m/s, rad/s), or the foot deeper than this (m).
LIMITS = (("diverged_speed", 1e3), ("too_deep", 0.05))
#: m the linear joint pulls back after a release (the paper controller's retract, and the plant watchdog's).
RETRACT_STROKE = 0.03
BISECTIONS = 24  # a touchdown or lift-off is located inside its substep to 2^-24 of it

NX = sum(n for _, n in STATE_LAYOUT)
NFRIC = sum(n for _, n in FRIC_LAYOUT)


def offsets(layout) -> dict[str, int]:
    """Where each named block of ``layout`` starts."""
    out, i = {}, 0
    for name, n in layout:
        out[name] = i
        i += n
    return out


def size(layout) -> int:
    """The length of a vector laid out by ``layout``."""
    return sum(n for _, n in layout)


def rim_angles() -> list[tuple[float, float]]:
    """(cos, sin) of the ``N_RIM`` points evenly on the rim of the foot's sole (a disc)."""
    return [(math.cos(2 * math.pi * i / N_RIM), math.sin(2 * math.pi * i / N_RIM)) for i in range(N_RIM)]


def manifest_entry() -> dict:
    """The layouts as ``MANIFEST.json`` records them (under ``"closed_loop"``)."""

    def pairs(layout):
        return [[name, n] for name, n in layout]

    return {
        "n_rim": N_RIM,
        "rim_angles": rim_angles(),
        "state": pairs(STATE_LAYOUT),
        "fric": pairs(FRIC_LAYOUT),
        "surface": pairs(SURFACE_LAYOUT),
        "control": pairs(CONTROL_LAYOUT),
        "cstate": pairs(CSTATE_LAYOUT),
        "loop": pairs(LOOP_LAYOUT),
        "phases": list(PHASES),
        "exhausted": list(EXHAUSTED),
        "joint_stops": [list(j) for j in JOINT_STOPS],
        "event_kinds": list(EVENT_KINDS),
        "rigid_mode": pairs(RIGID_MODE_LAYOUT),
        "rigid": pairs(RIGID_LAYOUT),
        "rigid_modes": list(RIGID_MODES),
        "rigid_thresholds": dict(RIGID_THRESHOLDS),
        "bounced": BOUNCED,
        "status": [[name, code, message] for name, code, message in STATUS],
        "limits": dict(LIMITS),
        "retract_stroke": RETRACT_STROKE,
    }


def _variant_lines(axes: int, renamed: list[str]) -> list[str]:
    """The header's lines that differ between the model's variants: x's blocks, q's and z's sizes, the stops.

    ``renamed``: the loop functions the drivers call by their plain names, which this variant's build maps to
    its own (``<name>_axes2``): one driver source serves every variant.
    """
    _, velocities, _ = variant_layouts(axes)
    stops = joint_stops(axes)
    coordinates = variant_layouts(axes)[0]
    layout = state_layout(axes)
    suffix = "" if axes == 1 else f"_axes{axes}"
    return [
        f"#define NX {size(layout)}",
        # x's blocks and sizes, and each velocity's place in z: the drivers type no size of the model by hand.
        *(f"#define X_{name.upper()} {i}" for name, i in offsets(layout).items()),
        f"#define NQ {len(coordinates)}",
        f"#define NZ {len(velocities)}",
        *(f"#define Z_{name.upper()} {i}" for i, name in enumerate(velocities)),
        f"#define NSTOPS {len(stops)}",
        "#define STOP_COORDINATES {" + ", ".join(str(j[3]) for j in stops) + "}",
        "#define STOP_RATES {" + ", ".join(str(j[4]) for j in stops) + "}",
        # the rigid contact's mode vector and constants, whose stops' blocks are the variant's
        f"#define NMODE {size(rigid_mode_layout(axes))}",
        *(f"#define MODE_{name.upper()} {i}" for name, i in offsets(rigid_mode_layout(axes)).items()),
        *(f"#define RIGID_{name.upper()} {i}" for name, i in offsets(rigid_layout(axes)).items()),
        *(f"#define {name} {name}{suffix}\n#define {name}_work {name}{suffix}_work" for name in renamed),
    ]


def c_header(sz_arg: int, sz_res: int, lanes: list[str], renamed: dict[int, list[str]] | None = None) -> str:
    """``closed_loop_layout.h``: the vector sizes, offsets, codes and thresholds the drivers share with the model.

    ``sz_arg``, ``sz_res``: the most argument and result pointers a loop function takes, its nested calls'
    included (CasADi's ``sz_arg``/``sz_res``): the driver's ``arg``/``res`` arrays are that long.
    ``lanes``: the functions :mod:`derive.lanes` prints, declared for the driver.  ``renamed``: per variant
    other than the paper's, the loop functions its build (``-DSM_AXES=<axes>``) maps to its own.
    """
    fric = offsets(FRIC_LAYOUT)
    cstate = offsets(CSTATE_LAYOUT)
    renamed = renamed or {}
    variants = []
    for axes in AXES:
        variants.append(f"#{'if' if axes == AXES[0] else 'elif'} SM_AXES == {axes}")
        variants += _variant_lines(axes, renamed.get(axes, []))
    variants += ["#else", '#error "SM_AXES: the model has no such compliance variant"', "#endif"]
    lines = [
        "/* Written by derive/layouts.py (make derive): the closed-loop driver's layouts. Do not edit. */",
        "#ifndef CLOSED_LOOP_LAYOUT_H",
        "#define CLOSED_LOOP_LAYOUT_H",
        '#include "spacemanip_model.h"',
        "",
        "/* The compliance's variant the drivers are compiled for (compliance.axes): 1 unless the build says. */",
        "#ifndef SM_AXES",
        "#define SM_AXES 1",
        "#endif",
        *variants,
        f"#define NRIM {N_RIM}",
        f"#define NFRIC {NFRIC}",
        f"#define TOUCHING {fric['touching']}",
        f"#define SLIPPING {fric['slipping']}",
        f"#define SLID {fric['slid']}",
        f"#define NCS {size(CSTATE_LAYOUT)}",
        f"#define CS_PHASE {cstate['phase']}",
        f"#define CS_EXHAUSTED {cstate['exhausted']}",
        f"#define BISECTIONS {BISECTIONS}",
        *(f"#define SURFACE_{name.upper()} {i}" for name, i in offsets(SURFACE_LAYOUT).items()),
        *(f"#define {name.upper()} {value!r}" for name, value in RIGID_THRESHOLDS),
        f"#define BOUNCED {BOUNCED}",
        f"#define SZ_ARG {sz_arg}",
        f"#define SZ_RES {sz_res}",
        *(f"#define {name.upper()} {value!r}" for name, value in LIMITS),
        "",
        "enum { " + ", ".join(f"SM_{name} = {code}" for name, code, _ in STATUS) + " };",
        "enum { " + ", ".join(f"MODE_{name.upper()}_CONTACT = {i}" for i, name in enumerate(RIGID_MODES)) + " };",
        "enum { "
        + ", ".join(f"EV_{kind.upper().replace(' ', '_').replace('-', '')} = {i}" for i, kind in enumerate(EVENT_KINDS))
        + " };",
        "",
        f"#define SM_LANES {LANES} /* runs per call of the period over lanes (derive/lanes.py) */",
        *(f"int {name}(const double **arg, double **res);" for name in lanes),
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)
