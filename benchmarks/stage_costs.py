"""``make bench``, row 8: where a compliant sample's time goes, and what that leaves of a real-time factor of 1,000.

Each generated function a sample calls is timed in C by ``stage_costs.c`` (compiled here, loaded beside the
library the loop runs), at two states of the benchmark's case: the foot clear of the surface (free flight,
where an RK4 stage skips the contact) and the foot pushing with all eight rim points down.  Weighted by the
run's share of each, they give the generated code's time per sample; beside it, row 1's C loop alone
(``sm_run``, no result assembled) and what the whole :func:`~spacemanip.simulate` call adds.  The ceilings are
the generated code's alone, so measured together: what is left with no driver and no Python at all, and with
the contact free in every RK4 stage as well.
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from spacemanip import Robot, Scenario, simulate
from spacemanip.model.backend import compiled_library, compiler
from spacemanip.run.case import loop_inputs
from spacemanip.run.control import load_gains
from spacemanip.run.native import Driver

HARNESS = Path(__file__).with_name("stage_costs.c")
VECTORS = ("x", "fric", "u", "cstate", "wrench", "sensor_sum")  # then p, surface, control: the harness's order
STATES = (("clear", 20.0), ("pushing", 3.0))  # s into the 30 s push case: free flight; all rim points down
CALLS, REPEATS = 2_000, 60  # short means, many, the functions taking turns: a shared VM's slow spells last seconds


def _loop(scenario: Scenario, robot: Robot, duration: float) -> tuple[Driver, tuple]:
    """The compiled loop of ``scenario`` with the paper's controller, one RK4 substep a sample, not yet run;
    and its arguments (``p``, ``surface``, ``control`` first)."""
    args = loop_inputs(scenario, robot, load_gains(), duration, scenario.rates.manipulator, 1).args()
    return Driver(*args, external=False, aligned=robot.aligned_geometry, sensor=scenario.sensor), args


def timed_simulate(scenario: Scenario, robot: Robot) -> tuple[float, float]:
    """One :func:`~spacemanip.simulate` call of ``scenario`` on ``robot``: its time and, inside it, its C loop's
    (``Driver.run``; the rest is Python: the inputs, the result and its metrics), s."""
    inner: list[float] = []
    run = Driver.run

    def timed_run(loop: Driver) -> int:
        t0 = time.perf_counter()
        try:
            return run(loop)
        finally:
            inner.append(time.perf_counter() - t0)

    Driver.run = timed_run
    try:
        t0 = time.perf_counter()
        simulate(scenario, robot=robot)
        whole = time.perf_counter() - t0
    finally:
        Driver.run = run
    return whole, sum(inner)


def _inputs(scenario: Scenario, robot: Robot) -> str:
    """The harness's input file: the vectors' lengths, then each state's vectors, one per line."""
    lines = []
    for _, t in STATES:
        loop, args = _loop(scenario, robot, t)
        loop.run()
        vectors = [np.array(getattr(loop.sim, name)[:]) for name in VECTORS] + [np.asarray(a) for a in args[:3]]
        if not lines:
            lines.append(" ".join(str(len(v)) for v in vectors))
        lines += [" ".join(repr(float(a)) for a in v) for v in vectors]
    return "\n".join(lines) + "\n"


def stage_costs(scenario: Scenario, robot: Robot) -> dict[tuple[str, str], float] | None:
    """Each function's time per call in C, ns, by (function, state), at the ``STATES`` of ``scenario`` on
    ``robot``; None without a C compiler or without the aligned geometry (the functions timed are its own)."""
    cc = compiler()
    if cc is None or not robot.aligned_geometry:
        return None
    with tempfile.TemporaryDirectory() as scratch:
        exe, data = Path(scratch) / "stage_costs", Path(scratch) / "inputs.txt"
        subprocess.run([cc, "-O2", "-o", str(exe), str(HARNESS), "-ldl"], check=True, capture_output=True)
        data.write_text(_inputs(scenario, robot))
        out = subprocess.run(
            [str(exe), str(compiled_library()), str(data), str(CALLS), str(REPEATS)],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    return {(name, where): float(ns) for name, where, ns in (line.split() for line in out.splitlines())}


def bench_stage_costs(rows_out: list[str], scenario: Scenario, robot: Robot, loop: dict[str, float]) -> dict:
    """Row 8 into ``rows_out`` and the ceilings of the real-time factor, for ``scenario`` on ``robot``.

    ``loop``: row 1's numbers, s per sample: ``loop_alone``, the C loop's fastest run, and ``python``, the least
    a :func:`~spacemanip.simulate` call adds to its own loop (:func:`timed_simulate`); ``pushing``, the fraction
    of samples with the foot down.
    """
    costs = stage_costs(scenario, robot)
    if costs is None:
        rows_out.append("8. where a sample's time goes: skipped (no C compiler, or not the aligned geometry)")
        return {}
    rows_out.append(
        f"8. where a sample's time goes, the case of row 1: each generated function timed in C (fastest of {REPEATS} "
        f"means over {CALLS:,} calls, the functions taking turns), the foot clear (free flight) and pushing "
        "(8 rim points down)"
    )
    rows_out.append(f"{'function':<34} {'clear':>9} {'pushing':>9}")
    names = ("contact_update", "closed_loop_period", "closed_loop_substep", "closed_loop_derivative")
    for name in names:
        rows_out.append(f"{name:<34} {costs[name, 'clear']:>6.0f} ns {costs[name, 'pushing']:>6.0f} ns")
    f = loop["pushing"]
    generated = f * costs["closed_loop_period", "pushing"] + (1 - f) * costs["closed_loop_period", "clear"]
    dynamics = costs["closed_loop_derivative", "clear"]  # a stage that skips the contact: the dynamics alone
    contact = costs["closed_loop_derivative", "pushing"] - dynamics  # the contact in one RK4 stage
    alone, python = loop["loop_alone"] * 1e9, loop["python"] * 1e9
    rows_out.append(
        f"a sample ({f:.0%} of them pushing): the generated code {generated:.0f} ns; the C loop's fastest run "
        f"{alone:.0f} ns (the driver's records, events and checks besides), Python (inputs, result, metrics) "
        f"{python:.0f} ns more: these two measured in whole runs, which a shared VM's slow spells stretch by up to 2×"
    )
    rows_out.append(
        f"per RK4 stage: the 9-DOF dynamics {dynamics:.0f} ns (4 a sample, {4 * dynamics:.0f} ns), the 8-point contact "
        f"{contact:.0f} ns more while the foot pushes (3 stages a sample; the first reuses the update's wrench)"
    )
    # Ceilings from the generated code alone, all measured together: no driver, no Python, then no contact in
    # the RK4 stages either.  A means can at most remove its share.
    bare = generated - f * 3 * contact
    rows_out.append(
        f"ceilings, the generated code alone (no driver, no Python): real-time factor {1e6 / generated:.0f}; with the "
        f"contact free in every RK4 stage as well ({bare:.0f} ns a sample): {1e6 / bare:.0f}"
    )
    return {
        "rtf_loop": 1e6 / alone,
        "rtf_generated": 1e6 / generated,
        "rtf_bare": 1e6 / bare,
        "dynamics": dynamics,
    }
