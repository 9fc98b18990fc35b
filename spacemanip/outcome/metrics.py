"""Metrics of a closed-loop run: the push's force, settling, slip, attitude, travel, complementarity.

:func:`evaluate` measures a run and judges it: the verdict's entries and their limits are
:mod:`spacemanip.outcome.verdict`'s (its :data:`~spacemanip.outcome.verdict.RULES`), read from these metrics.  The
sole's
sliding on the surface (the friction model's slip, ``slip_distance``) is what ``no_slip`` judges: the paper's
push "without any shock forces nor slips".  The ground's own elastic give under a sole that sticks to it is
not a slip: ``ground_give`` (the foot's centre along the surface from the push's flattest sample on) is
reported beside its prediction ``ground_give_predicted`` (``F_d tan β / k_t``) and fails no run.
"""

from __future__ import annotations

import math
from functools import cache, lru_cache
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from spacemanip.config.robot import Robot
from spacemanip.model.backend import GeneratedFunction, load_function
from spacemanip.model.contact import rim_offsets
from spacemanip.outcome.verdict import Verdict, judge

__all__ = [
    "METRIC_UNITS",
    "across_the_arm",
    "attitude_error_deg",
    "check_remeasured",
    "evaluate",
    "format_metrics",
    "metric_unit",
    "travel",
]

EARLY_END = ("stroke exhausted", "travel exhausted")  # the controller's events that end a push early
SETTLE_BAND = 0.05  # the band around F_d the settling time is measured to (its limit: verdict.SETTLE_LIMIT)
#: The unit of each metric with one (a key ending in ``_deg`` is in degrees: :func:`metric_unit`).
METRIC_UNITS = {
    "peak_force": "N",
    "desired_force": "N",
    "touchdown_time": "s",
    "settling_time": "s",
    "slip_distance": "m",
    "ground_give": "m",
    "ground_give_predicted": "m",
    "base_drift": "m",
    "base_velocity_change": "m/s",
    "linear_travel_used": "m",
    "linear_travel_left": "m",
    "linear_past_stop": "m",
    "push_ended_early_at": "s",
    "saturation_time": "s",
    "push_start": "s",
    "push_end": "s",
    "flat_time": "s",
    "force_rms_error_after_settling": "N",
    "slope_across_arm_deg": "deg",
    "min_normal_force": "N",
    "max_penetration": "m",
    "overshoot": "× F_d",  # ratios to the desired force
    "steady_error": "× F_d",
}


def metric_unit(key: str) -> str:
    """The unit of the metric ``key`` as a report prints it ("" for a count, a flag or a name).

    Parameters
    ----------
    key
        A metric's name (a key of :attr:`spacemanip.Result.metrics`).

    Examples
    --------
    >>> metric_unit("settling_time"), metric_unit("max_attitude_error_deg"), metric_unit("push_end_reason")
    ('s', 'deg', '')
    """
    return METRIC_UNITS.get(key, "deg" if key.endswith("_deg") else "")


# What a reader of one run looks at first, in this order (``format_metrics``; the rest behind ``--all``).
HEADLINE = (
    "desired_force",
    "peak_force",
    "touchdown_time",
    "settling_time",
    "steady_error",
    "slip_distance",
    "ground_give",
    "ground_give_predicted",
    "max_attitude_error_deg",
    "push_end_reason",
    "linear_travel_left",
)
#: A draw is feasible when its friction covers the slope across the arm's plane with this margin: the push's
#: dynamic peak of ``|T|/N`` rises above ``tan β`` (the two-axis and flight guide gives the measurement).
FRICTION_MARGIN = 1.1
PULL_TOLERANCE = 1e-6  # N: a sample's mean normal force below −this pulls (the impulse's round-off is ~1e-12 N)


@cache
def _attitude_error() -> GeneratedFunction:
    return load_function("attitude_error")  # safe to share: each thread gets its own buffers


def attitude_error_deg(quat: np.ndarray) -> np.ndarray:
    """The size of the attitude error the controller feeds back (the generated ``attitude_error``), degrees.

    Parameters
    ----------
    quat
        Base quaternions (w, x, y, z), shape (n, 4).

    Examples
    --------
    >>> import numpy as np
    >>> half = np.radians(0.25)  # a quarter of a degree about the base's y axis
    >>> attitude_error_deg(np.array([[1.0, 0.0, 0.0, 0.0], [np.cos(half), 0.0, np.sin(half), 0.0]])).round(6)
    array([0. , 0.5])
    """
    theta = _attitude_error().batch(quat)[0]
    return np.degrees(np.linalg.norm(theta, axis=1))


def _worst_attitude_errors(quat: np.ndarray, after: int | None = None) -> tuple[float, float | None]:
    """The largest :func:`attitude_error_deg` of ``quat``'s samples, and of those from sample ``after`` on.

    The error's size, ``2 atan2(|v|, |w|)`` (the generated function's), grows with ``|v|² / w²``: that ranks
    the samples in a few vector operations and the generated function is evaluated at the worst ones only
    (its values there; another sample's within rounding, 1e-15 relative, could only be one it ties with).
    """
    w, x, y, z = np.ascontiguousarray(quat.T)  # one gather from the records' rows, then contiguous passes
    rank = (x * x + y * y + z * z) / (w * w)
    if not np.all(np.isfinite(rank)):  # w = 0 somewhere (a half turn): rank by the function itself
        rank = attitude_error_deg(quat)
    worst = [int(np.argmax(rank))]
    if after is not None:
        worst.append(after + int(np.argmax(rank[after:])))
    errors = attitude_error_deg(quat[worst])
    return float(errors[0]), float(errors[-1]) if after is not None else None


def travel(result) -> tuple[dict[str, Any], float]:
    """Each joint's travel used, the travel left at its closest, how far past a stop it went; the worst share of a give.

    Linear in m, rotary and hinge in degrees.  "Left" is negative past an end;
    the depth past a stop also counts the excursions between samples that the
    compiled loop saw (``result.stop_peak``).  The share: the deepest depth past a stop as a share of that
    stop's give (``stop_give``), ≤ 1 exactly when every joint is within its give.

    Examples
    --------
    >>> from spacemanip import simulate
    >>> used, share = travel(simulate(duration=1.0))
    >>> share, round(used["linear_travel_left"], 3)  # within every give; m to the nearer end of the stroke
    (0.0, 0.049)
    """
    m: dict[str, Any] = {}
    share = 0.0
    stops = result.variant.joint_stops  # the variant's joints (a gimbal's roll hinge too)
    coordinates = result.q[:, [iq for *_, iq, _ in stops]]  # one pass over the run, not one per reduction
    lows, highs = coordinates.min(axis=0, initial=np.inf), coordinates.max(axis=0, initial=-np.inf)
    for j, (name, section, limits, _, _) in enumerate(stops):
        joint = getattr(result.scenario.params, section)
        lo, hi = getattr(joint, limits)
        x_min, x_max = float(lows[j]), float(highs[j])
        depth = max(float(result.stop_peak[j]), lo - x_min, x_max - hi, 0.0)
        share = max(share, depth / joint.stop_give)  # rounding keeps depth <= give exactly as share <= 1
        scale, unit = (1.0, "") if name == "linear" else (math.degrees(1.0), "_deg")
        m[f"{name}_travel_used{unit}"] = [scale * x_min, scale * x_max]
        m[f"{name}_travel_left{unit}"] = scale * min(x_min - lo, hi - x_max)
        m[f"{name}_past_stop{unit}"] = scale * depth
    return m, share


def across_the_arm(result) -> dict[str, Any]:
    """What the slope across the arm's plane demands of friction, whatever the controller (a physical bound).

    The arm moves the foot only in its plane (the rotary joint turns about
    its axis ``y``, the linear joint slides in that plane); with the main
    body's attitude held (Eq. 12) the foot and the base cannot part along
    ``y``, so while the foot sticks no body of the robot accelerates along
    it and the surface's force ``N n + T`` has no ``y`` component.  The least
    tangential force that does that is ``|T| = N tan β`` with ``sin β = n·y``:
    the push needs friction ``μ ≥ tan β`` across the arm's plane, and the
    ground's tangential spring ``k_t`` (of the whole foot) gives under it by
    ``F_d tan β / k_t`` (``ground_give_predicted``, beside the measured
    ``ground_give``).  Beyond ``μ`` the foot slides with any law that holds
    the attitude (``friction_short_across``); a draw is ``infeasible`` when
    ``μ < FRICTION_MARGIN tan β``, the margin covering the push's dynamic
    peak of ``|T|/N`` above its static ``tan β``.

    Parameters
    ----------
    result
        A run (its scenario and its initial attitude).

    Examples
    --------
    >>> from spacemanip import Scenario, simulate
    >>> a = across_the_arm(simulate(Scenario.from_settings(**{"surface.azimuth_deg": 90.0}), duration=0.05))
    >>> round(a["slope_across_arm_deg"], 1), round(a["friction_needed_across"], 3), a["infeasible"]
    (10.0, 0.176, False)
    """
    s = result.scenario
    across = _arm_axis(tuple(map(float, result.base_attitude[0])), tuple(s.params.link1.joint_axis))
    sin_b = min(abs(float(across @ s.surface.normal)), 1.0)
    ratio = sin_b / math.sqrt(1.0 - sin_b * sin_b) if sin_b < 1.0 else math.inf
    return {
        "slope_across_arm_deg": math.degrees(math.asin(sin_b)),
        "friction_needed_across": ratio,
        "ground_give_predicted": s.desired_force * ratio / s.surface.tangential_stiffness,
        "friction_short_across": bool(ratio > s.surface.friction),
        "infeasible": bool(FRICTION_MARGIN * ratio > s.surface.friction),
    }


@lru_cache(maxsize=64)
def _arm_axis(quat: tuple[float, ...], axis: tuple[float, ...]) -> np.ndarray:
    """The rotary joint's axis, inertial, for a base at attitude ``quat`` (w, x, y, z): a campaign's runs start
    from a few attitudes, and scipy's rotation costs more than the rest of :func:`across_the_arm` (kept by value:
    the same numbers for the same attitude)."""
    base = Rotation.from_quat(np.roll(np.array(quat), -1)).as_matrix()  # (w, x, y, z) → scipy's (x, y, z, w)
    across = base @ np.array(axis)
    across.flags.writeable = False
    return across


def rigid_contact_checks(result, robot=None) -> dict[str, Any]:
    """Complementarity of a run, checked from its records alone (not the driver's modes).

    ``min_normal_force``: the least of :attr:`~spacemanip.outcome.results.Result.normal_force`
    (N, negative: the surface pulled); ``pulling_samples``: how many samples pulled; ``max_penetration``: the
    deepest any rim point went below the surface at a sample (m, 0 if none): the compliant drivers' own reduction
    (``result.depth_peak``, their lowest rim point at each recorded state), else from ``q`` and the rim's
    geometry (the two agree to 1e-15 m, tests/test_metrics_reduced.py).  A rigid surface only pushes and is not
    entered; a compliant one is entered by its own spring's compression.
    ``robot``: the run's :class:`~spacemanip.config.robot.Robot`, made from its parameters when None.
    """
    fn = result.normal_force
    depth = result.depth_peak if result.depth_peak is not None else rim_depth(result, robot)
    return {
        "min_normal_force": float(fn.min(initial=0.0)),
        "pulling_samples": int((fn < -PULL_TOLERANCE).sum()),
        "max_penetration": max(float(depth), 0.0),
    }


def rim_depth(result, robot=None) -> float:
    """The deepest any rim point of ``result`` went below the surface at a sample, m (≤ 0: none did), from ``q``.

    The poses of the samples' feet (``Robot.ee_pose``) and the rim's geometry: what
    :func:`rigid_contact_checks` reads for a run whose driver did not reduce it (the rigid model's, a plant
    served over UDP).
    """
    s = result.scenario
    rim = rim_offsets(s.params)
    # Every rim point is one sole radius from the sole's centre: a sample whose centre is farther than that
    # from the surface has its whole rim above it, and needs no pose (most of a run is free flight).
    near = np.flatnonzero(s.surface.gap(result.ee_position) < s.params.end_effector.foot_half_length * (1 + 1e-9))
    depth = 0.0
    if near.size:
        pos, R3 = (robot if robot is not None else Robot(s.params)).ee_pose(result.q[near])
        # Rim point k's gap n·(pos + R r_k − origin) = gap(pos) + (Rᵀ n)·r_k: one product, not a point cloud.
        gaps = s.surface.gap(pos)[:, None] + (s.surface.normal @ R3) @ rim.T
        depth = -float(gaps.min())
    return depth


def evaluate(result, robot=None) -> tuple[dict[str, Any], Verdict]:
    """All metrics of ``result`` (a :class:`spacemanip.outcome.results.Result`, or a run's
    :class:`~spacemanip.outcome.records.RunRecords`) and its verdict (:mod:`spacemanip.outcome.verdict`).

    ``robot`` is the run's :class:`~spacemanip.config.robot.Robot` when the caller has it (a campaign's thousands of
    runs then load its functions once); None makes one from the run's parameters.

    Examples
    --------
    >>> from spacemanip import simulate
    >>> metrics, verdict = evaluate(simulate(duration=1.0))  # what a Result holds as .metrics and .verdict
    >>> metrics["touchdown_time"], verdict.passed, verdict.failed
    (0.5, False, ['push_completed'])
    """
    s = result.scenario
    t = result.t
    fn = result.force[:, 0]
    fd = s.desired_force
    # The first contact: a touchdown, or (rigid) a sole that lands flat at once, all its rim points together.
    touch = [e.t for e in result.events if e.kind in ("touchdown", "flat")]
    # The peak between samples, or a sample's mean force (how a rigid contact's impact impulse shows).
    m: dict[str, Any] = {"desired_force": fd, "peak_force": max(result.peak_force, float(fn.max(initial=0.0)))}
    m["touchdown_time"] = touch[0] if touch else None
    # t is the sample times in order: the samples from touchdown on are a tail.
    after_touch = int(np.searchsorted(t, touch[0], side="left")) if touch else None
    worst_attitude, worst_after_touch = _worst_attitude_errors(result.base_attitude, after_touch)
    m["max_attitude_error_deg"] = worst_attitude
    dt = t[1] - t[0] if len(t) > 1 else 0.0
    m["saturation_time"] = float(result.saturated.sum() * dt)
    m["base_drift"] = float(np.linalg.norm(result.base_position[-1] - result.base_position[0]))
    v = slice(result.variant.z_index("vx"), result.variant.z_index("vz") + 1)  # the base's velocity in z
    m["base_velocity_change"] = float(np.linalg.norm(result.z[-1, v] - result.z[0, v]))
    joints, give_share = travel(result)
    m.update(joints)
    m.update(across_the_arm(result))
    m.update(rigid_contact_checks(result, robot))
    early = [e for e in result.events if e.kind in EARLY_END]
    m["push_end_reason"] = f"{early[0].kind} ({early[0].detail})" if early else "planned"
    m["push_ended_early_at"] = early[0].t if early else None
    # What the verdict reads beside the metrics (verdict.RULES), not kept as metrics of their own.
    facts = {"run_end": float(t[-1]), "stop_give_share": give_share, "pushed": 0.0, "push_completed": False}
    if not touch:
        return m, judge({**m, **facts}, s, "flight")
    t0 = touch[0]
    # The push starts at the controller's first "push" sample; a controller that labels no phase pushes from touchdown.
    first_push = result.push_start_sample(after_touch)
    if first_push is None:  # the travel ran out at touchdown, or the controller never pushed
        return m, judge({**m, **facts}, s, "touched")
    push_start = t[first_push]
    push_end = early[0].t if early else push_start + s.push_duration
    facts["pushed"] = float(min(t[-1], push_end) - push_start)
    facts["push_completed"] = not early and bool(t[-1] >= push_end - dt)
    # t is sorted: the window t0 <= t <= push_end and the push's last second are ranges of samples, read as slices
    # (the same samples, in the same order, as the boolean masks over the whole run they stand for).
    a, b = after_touch, int(np.searchsorted(t, push_end, side="right"))
    window = slice(a, max(a, b))
    m["push_start"] = float(push_start)
    m["push_end"] = float(push_end)
    m["overshoot"] = float(fn[window].max() / fd - 1.0)
    outside = np.flatnonzero(np.abs(fn[window] - fd) > SETTLE_BAND * fd)
    last_out = t[a + outside[-1]] if outside.size else t0
    m["settling_time"] = float(last_out - t0) if last_out < push_end - dt else math.inf
    tail = slice(max(a, int(np.searchsorted(t, push_end - 1.0, side="left"))), window.stop)
    if tail.start >= tail.stop:  # a run cut short of the push's last second
        tail = window
    m["steady_error"] = float(np.mean(np.abs(fn[tail] - fd)) / fd)
    m["force_rms_error_after_settling"] = float(np.sqrt(np.mean((fn[tail] - fd) ** 2)))
    pushing = window.stop > a
    m["slip_distance"] = float(result.slid[window].max()) if pushing else 0.0
    # The foot's centre along the surface while it lies flattest (the most rim points touching) and pushes: the
    # push's own flattest, since a foot the hinge turns flat only during the release has not moved for that.
    if pushing:
        contacts = result.contacts[window]
        flat = a + np.flatnonzero(contacts == contacts.max())
        fall, lateral = s.surface.fall_line, s.surface.lateral
        p = result.ee_position[flat]
        along = np.stack([p @ fall, p @ lateral], axis=1)
        m["ground_give"] = float(np.linalg.norm(along - along[0], axis=1).max())
        m["flat_time"] = float(t[flat[0]])
        m["ee_tilt_final_deg"] = float(np.degrees(result.tilt_at(int(flat[-1]))))
    else:
        m["ground_give"] = math.inf
        m["flat_time"] = None
        m["ee_tilt_final_deg"] = float(np.degrees(result.tilt_at(len(t) - 1)))  # touchdown is a sample of t
    m["ee_tilt_initial_deg"] = float(np.degrees(result.tilt_at(0)))
    m["max_attitude_error_after_touchdown_deg"] = worst_after_touch
    return m, judge({**m, **facts}, s, "pushed")


def format_metrics(metrics: dict[str, Any], verdict: Verdict, everything: bool = False) -> str:
    """The verdict (its entries against their limits, ``overall`` last), the metrics that matter, the rest if asked.

    Parameters
    ----------
    metrics
        :func:`evaluate`'s metrics (``Result.metrics``).
    verdict
        Its verdict (``Result.verdict``).
    everything
        Also list every other metric (the CLI's ``--all``); otherwise one line says how many are left out.

    Examples
    --------
    >>> from spacemanip.outcome.verdict import Entry
    >>> m = {"peak_force": 3.08, "desired_force": 3.0, "base_drift": 0.07}
    >>> print(format_metrics(m, Verdict((Entry("no_shock", True, 3.08, 3.9, "N"),))))
    verdict:
      no_shock                                 PASS  3.08 <= 3.9 N
      overall                                  PASS
    metrics:
      desired_force                            3 N
      peak_force                               3.08 N
      (1 more with --all)
    """
    def row(k: str, v: Any) -> str:
        if isinstance(v, float):
            text = f"{v:.4g}"
        elif isinstance(v, list):
            text = "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
        else:
            text = str(v)
        return f"  {k:<40} {text} {metric_unit(k)}".rstrip()

    rows = ["verdict:", *verdict.lines(), "metrics:"]
    rows += [row(k, metrics[k]) for k in HEADLINE if k in metrics]
    rest = [k for k in metrics if k not in HEADLINE]
    if everything:
        rows += [row(k, metrics[k]) for k in rest]
    elif rest:
        rows.append(f"  ({len(rest)} more with --all)")
    return "\n".join(rows)


REMEASURED_RTOL = 1e-9  # a metric measured again on a loaded float64 series agrees to round-off


def _plain(x: Any) -> Any:
    """``x`` as a record keeps it: numpy's scalars as Python's, a non-finite float as its name (JSON has none)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


def _agree(a: Any, b: Any) -> bool:
    """Whether two plain values (:func:`_plain`) agree: numbers to :data:`REMEASURED_RTOL`, the rest exactly."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_agree(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_agree(x, y) for x, y in zip(a, b))
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool) and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=REMEASURED_RTOL, abs_tol=1e-12)
    return type(a) is type(b) and a == b


def check_remeasured(result, where: str) -> None:
    """Refuse a loaded run whose stored metrics or verdict are not those its series gives, measured again.

    Parameters
    ----------
    result
        A :class:`~spacemanip.outcome.results.Result` as loaded: its stored ``metrics`` and ``verdict``.
    where
        Its record, as a refusal names it.

    Raises
    ------
    ValueError
        Naming the first metric (or verdict entry) that differs: the record was edited or is another run's.

    Examples
    --------
    >>> import dataclasses
    >>> from spacemanip import simulate
    >>> run = simulate(duration=1.0)
    >>> check_remeasured(run, "run.json")  # a run's own metrics: nothing to say
    >>> edited = dataclasses.replace(run, metrics={**run.metrics, "peak_force": 1.0})
    >>> check_remeasured(edited, "run.json")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ValueError: run.json: metrics.peak_force is 1.0 but the series gives ...: refused
    """
    try:
        metrics, verdict = evaluate(result)
    except (ValueError, IndexError, KeyError, TypeError, ArithmeticError) as exc:
        raise ValueError(f"{where}: its series cannot be measured ({type(exc).__name__}: {exc})") from None
    stored, measured = _plain(result.metrics), _plain(metrics)
    for key in sorted(set(measured) | set(stored)):
        if key not in stored or key not in measured or not _agree(stored[key], measured[key]):
            raise ValueError(
                f"{where}: metrics.{key} is {stored.get(key, 'missing')!r} but the series gives "
                f"{measured.get(key, 'none')!r}: the record was edited or is another run's: refused"
            )
    if not _agree(_plain(result.verdict.to_record()), _plain(verdict.to_record())):
        entries = {e.name: e.passed for e in verdict.entries}
        wrong = [e.name for e in result.verdict.entries if entries.get(e.name) != e.passed] or ["its entries"]
        raise ValueError(f"{where}: verdict {wrong[0]} is not the one the series gives: the record was edited: refused")
