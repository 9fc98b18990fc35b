"""Gain synthesis over the surface's unknown stiffness, and the margin report.

The force PI is chosen from its bandwidth (the slow pole ``Ki/(1+Kp)`` of
Eq. 11's loop) and the proportional gain that maximizes the worst margin over
the stiffness grid and the rigid limit (Eq. 11's ``P = z⁻¹``); the attitude
PD from a natural frequency and damping on Eq. (14).  Every requirement is
checked at every grid point on the exact linearization, and then the
nonlinear closed loop (the compiled simulation, the paper's scenario on that
surface) runs at every grid point for the verdict: the linear margins say the
loops are stable near the operating point, the verdict says whether the
landing, the push and the release meet the paper's promise.

Longer than most modules: the design, its checks and the report's text and
JSON live together, so that what is printed and what is saved say the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import control as ct
import numpy as np

from spacemanip import Robot
from spacemanip.config.gains import Gains
from spacemanip.config.scenario import Scenario
from spacemanip.gain_design.linearization import linearize, operating_point
from spacemanip.gain_design.loops import (
    Margins,
    attitude_loop,
    force_loop,
    margins,
    paper_attitude_plant,
    paper_force_plant,
    state_space,
)
from spacemanip.model.layout import variant
from spacemanip.run.progress import progress_bar
from spacemanip.run.simulation import simulate_batch

__all__ = [
    "Design",
    "GridPoint",
    "Specs",
    "design",
    "format_report",
    "parse_specs",
    "pitch_inertia_of",
    "report_dict",
    "travel_left",
    "travel_notes",
]


@dataclass(frozen=True)
class Specs:
    """What the design must achieve (defaults: the issue's requirements).

    Parameters
    ----------
    force_bandwidth
        In rad/s: the force PI's slow pole.
    attitude_frequency, attitude_damping
        The attitude PD's ωn (rad/s) and ζ.
    gm_db, pm_deg, delay_margin_samples
        The required margins.
    stiffness, stiffness_points
        The grid's range (N/m) and size.
    restitutions
        The surface restitutions of the grid.
    sensor_delay
        Whole samples.
    """

    force_bandwidth: float = 8.0  # rad/s, the force loop's slow pole: recovers from the foot's landing within 2 s
    attitude_frequency: float = 0.5  # rad/s, natural frequency about the pitch axis
    attitude_damping: float = 0.8
    gm_db: float = 6.0
    pm_deg: float = 45.0
    delay_margin_samples: float = 2.0
    stiffness: tuple[float, float] = (1e2, 1e6)
    stiffness_points: int = 9
    restitutions: tuple[float, ...] = (0.3, 0.9)  # the surface's damping (Hunt–Crossley λ from each); 0.1: see README
    sensor_delay: int = 0  # samples

    def grid(self) -> np.ndarray:
        lo, hi = self.stiffness
        return np.logspace(math.log10(lo), math.log10(hi), self.stiffness_points)


SPEC_KEYS = {f for f in Specs.__dataclass_fields__}
#: Upper bounds of the specs whose size is a cost or a physical limit, and why.
SPEC_BOUNDS = {"stiffness_points": 50, "sensor_delay": 100, "gm_db": 60.0, "pm_deg": 90.0, "attitude_damping": 5.0}
SPEC_REASONS = {
    "stiffness_points": "each point is a nonlinear run and a linearization, ~0.5 s",
    "sensor_delay": "samples: 0.1 s at 1 kHz is past any force sensor",
    "gm_db": "no loop here reaches more",
    "pm_deg": "a phase margin past 90° is not a requirement",
    "attitude_damping": "ζ: an overdamped PD is not faster",
}


def parse_specs(
    items: dict[str, Any], stiffness: tuple[float, float] | None = None, restitutions: tuple[float, ...] | None = None
) -> Specs:
    """Specs from ``key=value`` pairs; unknown keys and non-positive values are refused.

    Parameters
    ----------
    items
        ``key=value`` pairs.
    stiffness
        The grid's range, N/m.
    restitutions
        The grid's restitutions.
    """
    values: dict[str, Any] = {}
    for key, value in items.items():
        if key not in SPEC_KEYS or key in ("stiffness", "restitutions"):
            raise ValueError(
                f"--spec {key}: unknown (known: {', '.join(sorted(SPEC_KEYS - {'stiffness', 'restitutions'}))})"
            )
        whole = isinstance(getattr(Specs(), key), int)
        if isinstance(value, bool) or not isinstance(value, int if whole else (int, float)):
            kind = "a whole number" if whole else "a number"
            raise ValueError(f"--spec {key}: expected {kind}, got {type(value).__name__} {value!r}")
        v = int(value) if whole else float(value)
        low = 2 if key == "stiffness_points" else 0
        if not math.isfinite(v) or v < low or (v == 0 and key != "sensor_delay"):
            raise ValueError(f"--spec {key}: must be {'>= ' + str(low) if low else '> 0'}, got {value!r}")
        if key in SPEC_BOUNDS and v > SPEC_BOUNDS[key]:
            raise ValueError(f"--spec {key}: must be <= {SPEC_BOUNDS[key]:g} ({SPEC_REASONS[key]}), got {value!r}")
        values[key] = v
    if stiffness is not None:
        lo, hi = stiffness
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise ValueError(f"--stiffness: expected 0 < low <= high, got {lo}:{hi}")
        values["stiffness"] = (lo, hi)
    if restitutions is not None:
        for e in restitutions:
            if not 0.0 < e <= 1.0:
                raise ValueError(f"--restitution: each must be in (0, 1], got {e}")
        values["restitutions"] = tuple(restitutions)
    return Specs(**values)


@dataclass
class GridPoint:
    """One surface of the grid and the margins of both loops on it.

    Parameters
    ----------
    stiffness, restitution
        The surface.
    force, attitude
        The two loops' margins.
    force_loop, attitude_loop
        The loops themselves.
    travel_left
        Rotary (rad) and linear (m) travel left at the operating point.
    nonlinear
        The nonlinear run's verdict on this surface (:func:`nonlinear_check`), or None when not run.
    """

    stiffness: float
    restitution: float
    force: Margins
    attitude: Margins
    force_loop: ct.StateSpace = field(repr=False)
    attitude_loop: ct.StateSpace = field(repr=False)
    travel_left: tuple[float, float] = (math.inf, math.inf)  # rotary (rad), linear (m) at the operating point
    nonlinear: dict[str, Any] | None = None


@dataclass
class Design:
    """The chosen gains, the margins at every grid point, the checks and the paper-model comparison.

    Parameters
    ----------
    gains, specs
        The chosen gains and the requirements.
    points
        One :class:`GridPoint` per surface.
    paper
        The margins of the paper's reduced models.
    hierarchy
        The three time scales' check.
    offset
        What a pure PD leaves under the push torque.
    failures
        Every linear requirement missed.
    nonlinear_failures
        Every grid point whose nonlinear run fails the verdict.
    """

    gains: Gains
    specs: Specs
    points: list[GridPoint]
    paper: dict[str, Margins]
    hierarchy: dict[str, Any]
    offset: dict[str, Any]
    failures: list[str]
    nonlinear_failures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Both checks: the linear margins and the nonlinear verdict at every grid point."""
        return not self.failures and not self.nonlinear_failures


def _min_margin_score(m: Margins, specs: Specs, dt: float) -> float:
    if not m.stable:
        return -1.0
    return min(m.gm_db / specs.gm_db, m.pm_deg / specs.pm_deg, m.delay_margin_s / (specs.delay_margin_samples * dt))


def design(
    scenario: Scenario,
    base: Gains,
    specs: Specs,
    choose: bool = True,
    progress: bool = False,
    nonlinear: bool = True,
) -> Design:
    """Choose the gains (``choose``) or only check ``base``, over the specs' stiffness grid.

    Parameters
    ----------
    scenario
        The case.
    base
        The starting gains (damping and hold kept).
    specs
        The requirements and the grid.
    choose
        Choose the gains (else only check ``base``).
    progress
        Show a progress bar over the grid (tqdm, on a terminal).
    nonlinear
        Run the nonlinear verdict at every grid point with the chosen gains (:func:`nonlinear_check`).
    """
    dt_f = 1.0 / scenario.rates.manipulator
    dt_a = 1.0 / scenario.rates.attitude
    w_min = 2 * math.pi / scenario.push_duration  # the force loop: slower than this the push is over
    # The attitude loop crosses over near 0.5–1 rad/s, slower than the force loop's band; below π/T_push
    # (periods over twice the push) the contact couples the base to slow modes that cannot act within the push.
    w_min_att = math.pi / scenario.push_duration
    drift = 1.0 / (10.0 * scenario.push_duration)  # modes slower than a tenth of the push are the base's drift
    plants = []
    ratio = scenario.surface.tangential_stiffness / scenario.surface.stiffness
    with progress_bar(len(specs.grid()) * len(specs.restitutions), "surfaces", progress) as bar:
        for k in specs.grid():
            for e in specs.restitutions:
                # Each surface gets its own operating point: the nonlinear loop run until it pushes, flat.
                surface = replace(
                    scenario.surface, stiffness=float(k), tangential_stiffness=ratio * float(k), restitution=e
                )
                op = operating_point(replace(scenario, surface=surface), base)
                lin = linearize(op)
                plants.append((float(k), e, state_space(lin["force"]), state_space(lin["attitude"]), travel_left(op)))
                bar.update(1)
    op = operating_point(scenario, base)

    gains = base
    if choose:
        best = None
        for kp in np.arange(0.05, 0.951, 0.05):
            trial = replace(base, normal_kp=float(kp), normal_ki=float(specs.force_bandwidth * (1 + kp)))
            rigid = margins(force_loop(paper_force_plant(dt_f), trial, specs.sensor_delay), w_min, drift)
            score = min(
                [_min_margin_score(rigid, specs, dt_f)]
                + [
                    _min_margin_score(margins(force_loop(P, trial, specs.sensor_delay), w_min, drift), specs, dt_f)
                    for _, _, P, _, _ in plants
                ]
            )
            if best is None or score > best[0]:
                best = (score, trial)
        gains = best[1]
        inertia = _pitch_inertia(op)
        wn, zeta = specs.attitude_frequency, specs.attitude_damping
        gains = replace(gains, attitude_kp=inertia * wn**2, attitude_kd=2 * zeta * wn * inertia)

    points = []
    for k, e, Pf, Pa, left in plants:
        Lf = force_loop(Pf, gains, specs.sensor_delay)
        La = attitude_loop(Pa, gains, specs.sensor_delay)
        points.append(GridPoint(k, e, margins(Lf, w_min, drift), margins(La, w_min_att, drift), Lf, La, left))
    inertia = _pitch_inertia(op)
    paper = {
        "force": margins(force_loop(paper_force_plant(dt_f), gains, specs.sensor_delay), w_min, drift),
        "attitude": margins(
            attitude_loop(paper_attitude_plant(inertia, dt_a), gains, specs.sensor_delay), w_min_att, drift
        ),
    }
    failures = []
    for pt in points:
        for name, m, dt in (("force", pt.force, dt_f), ("attitude", pt.attitude, dt_a)):
            if not m.stable:
                failures.append(f"{name} loop unstable at k = {pt.stiffness:.3g} N/m")
            elif not m.meets(specs.gm_db, specs.pm_deg, specs.delay_margin_samples * dt):
                failures.append(
                    f"{name} loop at k = {pt.stiffness:.3g} N/m: GM {m.gm_db:.1f} dB, PM {m.pm_deg:.1f}°, "
                    f"delay margin {m.delay_margin_s * 1e3:.1f} ms (need {specs.gm_db} dB, {specs.pm_deg}°, "
                    f"{specs.delay_margin_samples * dt * 1e3:.0f} ms)"
                )
    force_bw = gains.normal_ki / (1 + gains.normal_kp)
    att_bw = math.sqrt(gains.attitude_kp / min(scenario.params.main_body.inertia))
    sensor_rad = 2 * math.pi * scenario.rates.force_sensor
    hierarchy = {
        "force_bandwidth_rad_s": force_bw,
        "attitude_bandwidth_rad_s": att_bw,
        "sensor_rate_rad_s": sensor_rad,
        "attitude_below_force_over_10": att_bw <= force_bw / 10,
        "force_below_sensor_over_10": force_bw <= sensor_rad / 10,
    }
    if not hierarchy["attitude_below_force_over_10"]:
        failures.append(
            f"hierarchy: attitude bandwidth {att_bw:.3g} rad/s > force bandwidth/10 = {force_bw / 10:.3g} rad/s"
        )
    if not hierarchy["force_below_sensor_over_10"]:
        failures.append(
            f"hierarchy: force bandwidth {force_bw:.3g} rad/s > sensor rate/10 = {sensor_rad / 10:.3g} rad/s"
        )
    offset = _pd_offset(op, gains, inertia, dt_a, w_min_att)
    nonlinear_failures = []
    if nonlinear:
        checks = nonlinear_check(scenario, gains, [(p.stiffness, p.restitution) for p in points], progress)
        for pt, check in zip(points, checks, strict=True):
            pt.nonlinear = check
            if not check["passed"]:
                nonlinear_failures.append(
                    f"nonlinear verdict at k = {pt.stiffness:.3g} N/m, e = {pt.restitution:g}: "
                    f"{', '.join(check['failed'])} (peak {check['peak_force']:.3g} N, settles "
                    f"{check['settling_time']:.3g} s, slip {1e3 * check['slip']:.3g} mm)"
                )
    return Design(gains, specs, points, paper, hierarchy, offset, failures, nonlinear_failures)


def nonlinear_check(
    scenario: Scenario, gains: Gains, surfaces: list[tuple[float, float]], progress: bool = False
) -> list[dict[str, Any]]:
    """The verdict of the nonlinear closed loop (the compiled simulation) on each surface (stiffness, restitution).

    Each run is ``scenario`` with only the surface's stiffness (and the
    tangential stiffness in the same ratio) and restitution changed.  A run
    that diverges fails, with its reason.

    Parameters
    ----------
    scenario
        The case.
    gains
        The gains to check.
    surfaces
        (N/m, restitution) per run.
    progress
        Show a progress bar (tqdm, on a terminal).
    """
    ratio = scenario.surface.tangential_stiffness / scenario.surface.stiffness
    cases = [
        replace(scenario, surface=replace(scenario.surface, stiffness=k, tangential_stiffness=ratio * k, restitution=e))
        for k, e in surfaces
    ]
    out = []
    for r in simulate_batch(cases, gains, errors="keep", progress=progress):
        if isinstance(r, Exception):
            out.append(
                {
                    "passed": False,
                    "failed": [f"diverged: {r}"],
                    "peak_force": math.nan,
                    "settling_time": math.nan,
                    "slip": math.nan,
                }
            )
            continue
        m = r.metrics
        out.append(
            {
                "passed": r.verdict.passed,
                "failed": r.verdict.failed,
                "peak_force": float(m["peak_force"]),
                "settling_time": float(m.get("settling_time", math.inf)),
                "slip": float(m.get("slip_distance", math.inf)),
            }
        )
    return out


def travel_left(op) -> tuple[float, float]:
    """How far the rotary (rad) and the linear joint (m) are from their nearest end at the operating point."""
    p = op.scenario.params
    v = variant(p.compliance.axes)  # the operating point's own model: its q is that variant's
    return tuple(
        float(min(x - lo, hi - x))
        for x, (lo, hi) in (
            (op.q[v.q_index("theta1")], p.link1.angle_limits),
            (op.q[v.q_index("d")], p.link2.stroke),
        )
    )


def travel_notes(d: Design) -> list[str]:
    """The grid points whose operating point lies within the controller's travel margin of a stop."""
    g = d.gains
    notes = []
    for pt in d.points:
        for name, left, margin, unit in (
            ("rotary", math.degrees(pt.travel_left[0]), math.degrees(g.travel_rotary_margin), "°"),
            ("linear", pt.travel_left[1], g.travel_linear_margin, " m"),
        ):
            if left < margin:
                notes.append(
                    f"k = {pt.stiffness:.3g} N/m, e = {pt.restitution:g}: the {name} joint is {left:.3g}{unit} from "
                    f"its stop, inside the travel margin ({margin:.3g}{unit}): the push ends early near this point "
                    "and the loops hold only until then"
                )
    return notes


def pitch_inertia_of(scenario: Scenario, gains: Gains) -> float:
    """K33 about the pitch axis while pushing (Eq. 14's inertia).

    Parameters
    ----------
    scenario, gains
        The case and gains of the operating point.
    """
    return _pitch_inertia(operating_point(scenario, gains))


def _pitch_inertia(op) -> float:
    robot = Robot(op.scenario.params)
    K33, _, _ = robot.attitude_loop_reduction(op.q, op.z, np.zeros(robot.nz))
    return float(K33[1, 1])


def _pd_offset(op, gains: Gains, inertia: float, dt: float, w_min: float) -> dict[str, Any]:
    """What the pure PD of Eq. (12) leaves under a constant push torque, and the remedies."""
    robot = Robot(op.scenario.params)
    _, _, push_map = robot.attitude_loop_reduction(op.q, op.z, np.zeros(robot.nz))
    push = op.scenario.desired_force * op.scenario.surface.normal  # the surface's force on the robot
    torque = push_map @ push
    offset = float(np.linalg.norm(torque) / gains.attitude_kp)
    # Integral action as the alternative remedy: a PID with its integral corner a fifth of ωn.
    wn = math.sqrt(gains.attitude_kp / inertia)
    ki = gains.attitude_kp * wn / 5
    P = paper_attitude_plant(inertia, dt)
    pid = ct.ss([[1.0]], [[dt, 0.0]], [[ki]], [[gains.attitude_kp, gains.attitude_kd]], dt)
    with_i = margins(pid * P, w_min)
    without = margins(attitude_loop(P, gains), w_min)
    return {
        "push_torque_Nm": float(np.linalg.norm(torque)),
        "pd_offset_deg": math.degrees(offset),
        "remedy": "push feedforward (Eq. 13's F_s^d term, used by default)"
        if gains.attitude_push_feedforward
        else "none",
        "feedforward_offset_deg": 0.0 if gains.attitude_push_feedforward else math.degrees(offset),
        "pid_ki": ki,
        "pid_pm_deg": with_i.pm_deg,
        "pd_pm_deg": without.pm_deg,
    }


def report_dict(d: Design) -> dict[str, Any]:
    """The JSON report: gains, checks, and for every grid point and loop its open loop and margins."""

    def system(L: ct.StateSpace) -> dict[str, Any]:
        return {"A": L.A.tolist(), "B": L.B.tolist(), "C": L.C.tolist(), "D": L.D.tolist(), "dt": float(L.dt)}

    def mdict(m: Margins) -> dict[str, Any]:
        return {
            "gm_db": _finite(m.gm_db),
            "pm_deg": _finite(m.pm_deg),
            "delay_margin_s": _finite(m.delay_margin_s),
            "crossover_rad_s": _finite(m.w_gain_crossover),
            "phase_crossover_rad_s": _finite(m.w_phase_crossover),
            "stable": m.stable,
            "closed_loop_poles_max_abs": float(np.max(np.abs(m.closed_loop_poles))),
            "closed_loop_poles": [[float(z.real), float(z.imag)] for z in np.sort_complex(m.closed_loop_poles)],
        }

    return {
        "gains": d.gains.to_toml_dict(),
        "specs": {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.specs.__dict__.items()},
        "passed": d.passed,
        "failures": d.failures,
        "nonlinear_failures": d.nonlinear_failures,
        "hierarchy": d.hierarchy,
        "pd_offset": d.offset,
        "paper_models": {k: mdict(m) for k, m in d.paper.items()},
        "grid": [
            {
                "stiffness": p.stiffness,
                "restitution": p.restitution,
                "force": {**mdict(p.force), "open_loop": system(p.force_loop)},
                "attitude": {**mdict(p.attitude), "open_loop": system(p.attitude_loop)},
                "travel_left": {"rotary_deg": math.degrees(p.travel_left[0]), "linear_m": p.travel_left[1]},
                "nonlinear": None if p.nonlinear is None else {k: _jsonable(v) for k, v in p.nonlinear.items()},
            }
            for p in d.points
        ],
        "travel_notes": travel_notes(d),
    }


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _jsonable(v: Any) -> Any:
    return _finite(v) if isinstance(v, float) else v


def format_report(d: Design) -> str:
    """The margin table, the hierarchy check and the verdict, for the terminal."""
    g = d.gains
    lines = [
        "gains:",
        f"  force PI      Kp = {g.normal_kp:.3g}, Ki = {g.normal_ki:.3g} 1/s   (tangential Kp = {g.tangential_kp:.3g}, "
        f"Ki = {g.tangential_ki:.3g}; damping {g.normal_damping:.3g}/{g.tangential_damping:.3g} N s/m)",
        f"  attitude PD   KPθ = {g.attitude_kp:.4g} N m/rad, KDθ = {g.attitude_kd:.4g} N m s/rad"
        f"   (push feedforward {'on' if g.attitude_push_feedforward else 'off'})",
        "",
        f"{'k [N/m]':>9} {'e':>4} | {'force: GM dB':>12} {'PM °':>6} {'DM ms':>7} {'wc rad/s':>9} {'|p|max':>8} |"
        f" {'attitude: GM dB':>15} {'PM °':>6} {'DM ms':>7} {'wc rad/s':>9} {'|p|max':>8}",
    ]

    def cols(m: Margins) -> str:
        return (
            f"{m.gm_db:>12.1f} {m.pm_deg:>6.1f} {m.delay_margin_s * 1e3:>7.1f} {m.w_gain_crossover:>9.3g} "
            f"{np.max(np.abs(m.closed_loop_poles)):>8.5f}"
        )

    for p in d.points:
        lines.append(f"{p.stiffness:>9.3g} {p.restitution:>4.2g} | {cols(p.force)} |    {cols(p.attitude)}")
    lines.append(f"{'paper':>9} {'':>4} | {cols(d.paper['force'])} |    {cols(d.paper['attitude'])}")
    lines.append("  (paper: Eq. 11 as P(z) = z⁻¹, the rigid limit; Eq. 14 as 1/(K33 s²) with the hold)")
    notes = travel_notes(d)
    closest = min(math.degrees(p.travel_left[0]) for p in d.points), min(p.travel_left[1] for p in d.points)
    lines.append(
        f"  travel: every operating point is at least {closest[0]:.3g}° (rotary) and {closest[1]:.3g} m (linear) "
        "from a stop, outside the travel margins: the stops play no part in these loops"
        if not notes
        else "  travel: " + "\n  travel: ".join(notes)
    )
    worst = min(p.force.gm_db for p in d.points)
    best = max(p.force.gm_db for p in d.points)
    lines.append(
        f"  Eq. (11), the rigid limit, gives GM {d.paper['force'].gm_db:.1f} dB; "
        f"the exact loops {worst:.1f}–{best:.1f} dB:"
        "\n  optimistic where a lightly damped contact resonates, conservative where the surface damps it;"
        "\n  Eq. (14) holds above ~1 rad/s and misses the contact-coupled modes below ~0.3 rad/s."
    )
    h = d.hierarchy
    lines += [
        "",
        f"hierarchy: force bandwidth {h['force_bandwidth_rad_s']:.3g} rad/s, "
        f"attitude {h['attitude_bandwidth_rad_s']:.3g} rad/s, sensor {h['sensor_rate_rad_s']:.3g} rad/s -> "
        f"attitude <= force/10: {'yes' if h['attitude_below_force_over_10'] else 'NO'}, "
        f"force <= sensor/10: {'yes' if h['force_below_sensor_over_10'] else 'NO'}",
        f"pure PD offset under the push torque {d.offset['push_torque_Nm']:.3g} N m: {d.offset['pd_offset_deg']:.3g}° "
        f"(remedy: {d.offset['remedy']}; a PID instead, Ki = {d.offset['pid_ki']:.3g}, "
        f"takes the phase margin from {d.offset['pd_pm_deg']:.1f}° to {d.offset['pid_pm_deg']:.1f}°)",
        "",
    ]
    if any(p.nonlinear is not None for p in d.points):
        lines += [
            "nonlinear verdict (the compiled closed loop, the paper's scenario on each grid surface, these gains):",
            f"{'k [N/m]':>9} {'e':>4} | {'peak N':>7} {'settle s':>9} {'slip mm':>8} | verdict",
        ]
        for p in d.points:
            c = p.nonlinear
            verdict = "PASS" if c["passed"] else "FAIL: " + ", ".join(c["failed"])
            lines.append(
                f"{p.stiffness:>9.3g} {p.restitution:>4.2g} | {c['peak_force']:>7.3g} {c['settling_time']:>9.3g} "
                f"{1e3 * c['slip']:>8.3g} | {verdict}"
            )
        n_pass = sum(p.nonlinear["passed"] for p in d.points)
        lines.append(f"  {n_pass} of {len(d.points)} grid surfaces pass the nonlinear verdict")
    lines += [
        f"linear margins: {'PASS' if not d.failures else 'FAIL'}; "
        f"nonlinear verdict: {'PASS' if not d.nonlinear_failures else 'FAIL'}",
        "verdict: " + ("PASS" if d.passed else "FAIL"),
    ]
    lines += [f"  - {f}" for f in d.failures + d.nonlinear_failures]
    return "\n".join(lines)
