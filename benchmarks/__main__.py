"""``make bench``: speed, side by side with baselines, all numbers from one run.

1. The closed loop on the paper's case with a 30 s push asked for (32.5 s
   simulated at 1 kHz; the stroke ends the push at 6.7 s, ``stroke exhausted``,
   and the loop runs on through the release, the retract and free flight):
   the compiled path (one generated call per control period, driven
   from C), the Python-controller path (the same plant, the controller called
   from Python each period) and a naive baseline (``benchmarks/naive.py``:
   sympy Kane + ``lambdify`` + ``solve_ivp``); wall time, real-time factor,
   ratios and how far each trajectory is from the compiled one; and the same case with rigid contact
   (``rigid_loop.c``), against the compliant loop.
2. Batches: runs per minute of the default paper case, on 1 and on all cores; and the same runs in plain
   processes, the machine's own scaling that rows 2 and 6 are read against.
3. The dynamics alone: compiled C (ctypes), serialized CasADi, sympy Kane
   ``lambdify`` + ``numpy.linalg.solve``; per call and batched.
4. ``make derive``'s time.
5. ``import spacemanip``'s time, beside importing it with the derivation (as it was before).
6. The campaign runner: runs per minute on local processes and on a Dask ``LocalCluster``, 1 and all cores, and
   ``campaigns/paper_envelope.toml`` end to end on all cores (100,000-row figures: ``benchmarks/campaign_scale.py``).
7. Operations per sample of every loop function (``generated/MANIFEST.json``'s instruction counts), so that a
   change that costs speed shows in review.
8. Where a sample's time goes: each generated function timed in C (``benchmarks/stage_costs.py``), and the
   real-time factor's ceilings that leaves.
9. First use: the first ``spacemanip simulate`` from a fresh wheel install and from a fresh cache
   (``benchmarks/first_use.py``).
10. A design candidate: the flight configuration's linear margins on tune's grid, then 1,000 draws of the
    envelope flown with it on all cores.
Then the targets of the speed issue.  Row 1 also steps the same robot in MuJoCo (RK4 at 1 ms through
``mujoco.rollout``, ``benchmarks/mujoco_compare.py``, the ``[bench]`` extra) in turns with ``simulate()``, and row 6
runs ``campaigns/envelope_flight.toml`` (the gimbal, in SIMD lanes) beside ``paper_envelope.toml``.

Times are medians of repeated runs where a run is short, single runs where it is long.
"""

from __future__ import annotations

import argparse
import gc
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.first_use import bench_first_use  # noqa: E402
from benchmarks.plain import plain_runs  # noqa: E402
from benchmarks.stage_costs import bench_stage_costs, timed_simulate  # noqa: E402
from spacemanip import Robot, Scenario, simulate, simulate_batch  # noqa: E402
from spacemanip.model.layout import manifest  # noqa: E402
from spacemanip.run.case import check_run  # noqa: E402
from spacemanip.run.control import load_gains, paper_controller  # noqa: E402
from spacemanip.run.native import lanes  # noqa: E402
from spacemanip.run.simulation import simulate_many  # noqa: E402


def median_time(fn: Callable[[], object], repeat: int, number: int) -> float:
    """Median over ``repeat`` runs of the mean time of ``number`` calls, in seconds."""
    fn()
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        runs.append((time.perf_counter() - t0) / number)
    return float(np.median(runs))


def states(robot: Robot, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    Q = np.tile(robot.rest_configuration, (n, 1))
    quat = rng.normal(size=(n, 4))
    Q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    Q[:, 7] = rng.uniform(-0.5, 0.5, n)
    Q[:, 9] = rng.uniform(-0.3, 0.3, n)
    return Q, rng.normal(size=(n, 9)), rng.normal(size=(n, 5))


def bench_dynamics(args, rows_out: list[str]) -> None:
    """Per-call and batched mass matrix and forward dynamics, three paths."""
    compiled, serialized = Robot(backend="compiled"), Robot(backend="serialized")
    Q, Z, U = states(compiled, args.batch)
    q, z, u = Q[0], Z[0], U[0]
    rows: list[tuple[str, str, float, float]] = []
    for label, r in (("compiled (C, ctypes)", compiled), ("serialized (CasADi)", serialized)):
        rows.append(
            (
                "mass_matrix",
                label,
                median_time(lambda r=r: r.mass_matrix(q), args.repeat, 2000),
                median_time(lambda r=r: r.mass_matrix(Q), args.repeat, 1) / args.batch,
            )
        )
        rows.append(
            (
                "forward_dynamics",
                label,
                median_time(lambda r=r: r.forward_dynamics(q, z, u), args.repeat, 2000),
                median_time(lambda r=r: r.forward_dynamics(Q, Z, U), args.repeat, 1) / args.batch,
            )
        )
    if args.kane is not None:
        kane, build = args.kane
        qk = kane.state_from_quaternion_model(q)
        f_ee = np.zeros(6)
        small = max(1, args.batch // 20)
        qks = [kane.state_from_quaternion_model(x) for x in Q[:small]]
        label = f"sympy lambdify (built in {build:.0f} s)"
        rows.append(
            (
                "mass_matrix",
                label,
                median_time(lambda: kane.mass(qk, z), args.repeat, 200),
                median_time(lambda: [kane.mass(a, b) for a, b in zip(qks, Z)], 3, 1) / small,
            )
        )
        rows.append(
            (
                "forward_dynamics",
                label,
                median_time(lambda: np.linalg.solve(kane.mass(qk, z), kane.forcing(qk, z, u, f_ee)), args.repeat, 200),
                median_time(
                    lambda: [
                        np.linalg.solve(kane.mass(a, b), kane.forcing(a, b, c, f_ee)) for a, b, c in zip(qks, Z, U)
                    ],
                    3,
                    1,
                )
                / small,
            )
        )
    base = {fn: (call, batch) for fn, label, call, batch in rows if label.startswith("compiled")}
    rows_out.append(f"3. dynamics: batch of {args.batch} states, median of {args.repeat}")
    rows_out.append(f"{'function':<18} {'path':<34} {'per call':>11} {'×':>7} {'batched/state':>14} {'×':>7}")
    for fn, label, call, batch in rows:
        c0, b0 = base[fn]
        rows_out.append(
            f"{fn:<18} {label:<34} {call * 1e6:>8.2f} µs {call / c0:>7.1f} {batch * 1e6:>11.3f} µs {batch / b0:>7.1f}"
        )


def bench_closed_loop(args, rows_out: list[str]) -> dict[str, float]:
    """The paper's case with a long push: compiled, Python-controller and naive paths."""
    s = Scenario.from_settings(push_duration=args.push)
    robot = Robot(s.params)
    simulate(s, robot=robot, duration=0.1)  # warm: the library is built and loaded
    runs, alone = [], []
    for _ in range(args.repeat):  # each call with its C loop's share, for row 8's split of a sample
        whole, loop = timed_simulate(s, robot)
        runs.append(whole)
        alone.append(loop)
    ref = simulate(s, robot=robot)
    t_compiled = float(np.median(runs))
    t0 = time.perf_counter()
    py = simulate(s, controller=paper_controller(), robot=robot)
    t_python = time.perf_counter() - t0
    rows = [("compiled (generated period, C driver)", t_compiled, s.duration, "reference")]
    rows.append(("  its C loop alone (no result assembled)", float(np.median(alone)), s.duration, "the same run"))
    width = lanes()
    t0 = time.perf_counter()
    grouped = simulate_many([s] * width, [load_gains()] * width, {s.params: robot})
    t_lanes = (time.perf_counter() - t0) / width
    dl = np.abs(grouped[-1].q - ref.q).max() / np.abs(ref.q).max()
    rows.append((f"SIMD lanes ({width} runs per call), per run", t_lanes, s.duration, f"|Δq|/|q| {dl:.1e}"))
    dq = np.abs(py.q - ref.q).max() / np.abs(ref.q).max()
    rows.append(("Python controller (per-period path)", t_python, s.duration, f"|Δq|/|q| {dq:.1e}"))
    # The rigid model against the compliant loop: runs in pairs, each pair's ratio, so that the VM's drifting
    # speed (up to 2x over minutes) falls out of the ratio.
    rigid_case = Scenario.from_settings(push_duration=args.push, contact_model="rigid")
    pairs = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        rigid = simulate(rigid_case, robot=robot)
        t1 = time.perf_counter()
        simulate(s, robot=robot)
        pairs.append((t1 - t0, time.perf_counter() - t1))
    t_rigid = float(np.median([a for a, _ in pairs]))
    rows.append(("rigid contact (compiled, rigid_loop.c)", t_rigid, s.duration, f"{len(rigid.events)} events"))
    out = {"rtf": s.duration / t_compiled, "compiled": t_compiled, "per_sample": t_compiled / len(ref.t)}
    out["loop_alone"] = min(alone) / len(ref.t)
    out["python"] = min(a - b for a, b in zip(runs, alone)) / len(ref.t)
    out["pushing"] = float(np.mean(ref.contacts > 0))
    out["rigid_ratio"] = float(np.median([a / b for a, b in pairs]))
    out["rtf_lanes"] = s.duration / t_lanes
    if args.kane is not None:
        from benchmarks.naive import run_naive

        naive_s = s if args.naive_push is None else Scenario.from_settings(push_duration=args.naive_push)
        t0 = time.perf_counter()
        nv = run_naive(naive_s, args.kane[0])
        t_naive = time.perf_counter() - t0
        same = ref if naive_s is s else simulate(naive_s, robot=robot)
        df = np.abs(nv.force_normal - same.force[:, 0]).max()
        db = np.abs(nv.base_position - same.base_position).max()
        rows.append(
            ("naive (sympy lambdify + solve_ivp)", t_naive, naive_s.duration, f"|ΔF| {df:.1e} N, base {db:.0e} m")
        )
        out["naive_ratio"] = (t_naive / naive_s.duration) / (t_compiled / s.duration)
    rows_out.append(
        f"1. closed loop: the paper's case, {args.push:g} s push ({s.duration:g} s simulated, "
        f"{s.rates.manipulator:g} Hz control, k = {s.surface.stiffness:g} N/m), median of {args.repeat} (compiled)"
    )
    rows_out.append(f"{'path':<40} {'simulated':>9} {'wall':>10} {'real-time ×':>12} {'× slower':>9}  agreement")
    per_s = t_compiled / s.duration
    for label, wall, simulated, agree in rows:
        rows_out.append(
            f"{label:<40} {simulated:>7.1f} s {wall:>8.3f} s {simulated / wall:>12.1f} "
            f"{(wall / simulated) / per_s:>9.1f}  {agree}"
        )
    out.update(bench_mujoco(args, rows_out, s, robot))
    out.update(accuracy(robot))
    rows_out.append(
        f"accuracy, the default case (the golden trajectory's) against 10× finer RK4 substeps: force "
        f"{out['force_error']:.1e} N, end effector {out['ee_error']:.1e} m, main body {out['base_error']:.1e} m "
        "(bounds 1e-3 N, 1e-6 m)"
    )
    flat = accuracy(robot, **{"surface.inclination_deg": 0.0})
    rows_out.append(
        f"  the same on a level surface, where all rim points land at once and the foot need not turn flat: "
        f"{flat['force_error']:.1e} N, {max(flat['ee_error'], flat['base_error']):.1e} m (the error above is the "
        "foot's turn onto the slope: its hinge damping, c/I ≈ 500 1/s, and the rim points' springs)"
    )
    return out


def bench_mujoco(args, rows_out: list[str], s: Scenario, robot: Robot) -> dict[str, float]:
    """Row 1's MuJoCo line: the same bodies, joints and one plane contact stepped by MuJoCo (RK4, 1 ms) through
    ``mujoco.rollout``, taking turns with ``simulate()`` of the same case, the fastest of each
    (``benchmarks/mujoco_compare.py``); nothing when the ``[bench]`` extra is not installed."""
    try:
        import mujoco
    except ImportError:
        rows_out.append("  (MuJoCo not installed: pip install -e '.[bench]' for its comparison)")
        return {}
    from benchmarks.mujoco_compare import contact_share, mujoco_model, mujoco_rollout
    from spacemanip.run.case import prepare

    case = prepare(s, None, None, robot)
    ours = simulate(case)
    commands = np.ascontiguousarray(ours.commands[: case.n_samples])  # the compiled run's commands, open loop
    model, data, state = mujoco_model(case)
    states = mujoco_rollout(model, data, state, commands)  # warm: its thread pool and pages
    mj, sm = [], []
    for _ in range(max(5, args.repeat)):  # in turns, so that a slow spell of a shared host hits both
        t0 = time.perf_counter()
        mujoco_rollout(model, data, state, commands)
        t1 = time.perf_counter()
        simulate(case)
        t2 = time.perf_counter()
        mj.append(t1 - t0)
        sm.append(t2 - t1)
    t_mj, t_sm = min(mj), min(sm)
    touching = contact_share(model, states)
    rows_out.append(
        f"{'MuJoCo ' + mujoco.__version__ + ' (RK4 1 ms, mujoco.rollout)':<40} {s.duration:>7.1f} s {t_mj:>8.3f} s "
        f"{s.duration / t_mj:>12.1f} {t_mj / t_sm:>9.1f}  the same bodies, joints and one plane contact, our run's "
        f"commands open loop (its foot on the surface {touching:.0%} of the steps, ours "
        f"{np.mean(ours.contacts > 0):.0%})"
    )
    rows_out.append(
        f"  simulate() against MuJoCo, fastest of {len(mj)} turns each: {t_sm:.3f} s against {t_mj:.3f} s, "
        f"{t_mj / t_sm:.1f}× MuJoCo's speed"
    )
    return {"mujoco": t_mj, "mujoco_ours": t_sm, "mujoco_ratio": t_mj / t_sm}


def accuracy(robot: Robot, **overrides) -> dict[str, float]:
    """The default case's (with ``overrides``) largest differences from the same case at 10 RK4 substeps a sample."""
    s = Scenario.from_settings(**overrides)
    gains = load_gains()
    coarse = simulate(s, gains, robot=robot)
    fine = simulate(s, gains, duration=s.duration, robot=robot, substeps=10 * check_run(s, s.duration, robot))
    return {
        "force_error": float(np.abs(coarse.force - fine.force).max()),
        "ee_error": float(np.abs(coarse.ee_position - fine.ee_position).max()),
        "base_error": float(np.abs(coarse.base_position - fine.base_position).max()),
    }


def bench_batch(args, rows_out: list[str]) -> dict[str, float]:
    """Runs per minute of the default paper case: one worker, then one per core."""
    s = Scenario.paper()
    simulate(s, duration=0.1)
    out = {}
    cores = os.cpu_count() or 1
    rows_out.append(f"2. batch: {args.runs} runs of the default paper case ({s.duration:g} s simulated each)")
    rows_out.append(f"{'workers':<10} {'wall':>9} {'runs/min':>10} {'×':>6}")
    t0 = time.perf_counter()
    robot = Robot(s.params)
    for _ in range(args.runs // 4):
        simulate(s, robot=robot)
    out["one_by_one"] = 60 * (args.runs // 4) / (time.perf_counter() - t0)
    for workers in sorted({1, cores}):
        t0 = time.perf_counter()
        results = simulate_batch([s] * args.runs, workers=workers)
        wall = time.perf_counter() - t0
        assert all(r.verdict.passed for r in results)
        # Each measurement from the same memory: the last batch's records (2.7 MB a run) freed, else this one
        # faults in fresh pages (~5 µs each on this VM), which threads that fault together pay twice.
        del results
        out[workers] = 60 * args.runs / wall
        rows_out.append(f"{workers:<10} {wall:>7.2f} s {out[workers]:>10.0f} {out[workers] / out[1]:>6.2f}")
    rows_out.append(
        f"baseline: simulate() one run at a time, 1 worker, {args.runs // 4} runs: {out['one_by_one']:.0f} runs/min; "
        f"the batch's SIMD lanes on 1 worker: ×{out[1] / out['one_by_one']:.2f}"
    )
    out["cores"] = cores
    # The machine's own 1 → all-core scaling: the same runs in plain processes, nothing shared but the hardware.
    with multiprocessing.get_context("spawn").Pool(cores) as pool:
        pool.map(plain_runs, [1] * cores)  # started and warm before the clock
        one = pool.apply(plain_runs, (args.runs // 2,))
        every = max(pool.map(plain_runs, [args.runs // 2] * cores))
    out["own"] = cores * one / every
    rows_out.append(
        f"plain processes: {args.runs // 2} runs in 1, then in each of {cores} at once: ×{out['own']:.2f}"
        " (this machine's own scaling)"
    )
    return out


def bench_campaign(args, rows_out: list[str]) -> dict[str, float]:
    """Runs per minute of the default case through the campaign runner: local processes, then a Dask cluster.

    The Dask cluster is started (and each of its workers warmed by a run and a first small campaign) before the
    clock starts, as a lab's running cluster would be; the local pool is started inside the timing, as
    ``campaign run`` does.
    """
    from spacemanip.campaign import load_campaign, run_campaign

    out: dict[str, float] = {}
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as scratch:

        def campaign_of(runs: int, seed: int):
            path = Path(scratch) / f"default-{runs}-{seed}.toml"
            path.write_text(f"[campaign]\nruns = {runs}\nseed = {seed}\nretain_worst = 0\n")
            return load_campaign(path)

        campaign = campaign_of(args.campaign_runs, 1)
        rows_out.append(f"6. campaign runner: {args.campaign_runs} runs of the default paper case, results to Parquet")
        rows_out.append(f"{'execution':<30} {'wall':>9} {'runs/min':>10} {'×':>6}")
        base: dict[str, float] = {}

        def timed(label: str, **how) -> None:
            t0 = time.perf_counter()
            run_campaign(campaign, Path(scratch) / label.replace(" ", "_").replace(",", ""), progress=False, **how)
            rate = 60 * args.campaign_runs / (time.perf_counter() - t0)
            kind = label.split(",")[0]
            base.setdefault(kind, rate)
            out[label] = rate
            wall = 60 * args.campaign_runs / rate
            rows_out.append(f"{label:<30} {wall:>7.2f} s {rate:>10.0f} {rate / base[kind]:>6.2f}")

        for w in sorted({1, cores}):
            timed(f"local, {w} worker(s)", workers=w)
        out.update(bench_envelope(args, rows_out, scratch, out[f"local, {cores} worker(s)"]))
        try:
            from distributed import Client
        except ImportError:
            rows_out.append("  (dask's distributed not installed: no Dask rows)")
            return out
        from spacemanip.campaign.runner import local_cluster

        for w in sorted({1, cores}):
            with local_cluster(w) as cluster:  # the cluster ``--scheduler local:N`` starts
                address = cluster.scheduler_address
                with Client(address) as client:
                    client.run(plain_runs, 1)  # every worker, not only the one a small warm-up chunk lands on
                run_campaign(campaign_of(4 * w, 2), Path(scratch) / f"warm-{w}", scheduler=address, progress=False)
                timed(f"Dask LocalCluster, {w} worker(s)", scheduler=address)
    return out


#: The share of each core a campaign's worker gets on a quiet machine (measured: 96 % on 2 cores, the rest the
#: parent's and the kernel's): what the envelope row's CPU time projects its rate with, on a host that is shared.
QUIET_SHARE = 0.96


def bench_envelope(args, rows_out: list[str], scratch: str, default_rate: float) -> dict[str, float]:
    """Row 6's envelope lines: ``campaigns/paper_envelope.toml`` and ``campaigns/envelope_flight.toml`` (the same
    draws flown with the flight configuration's gimbal) end to end on all cores, beside the default case.

    From ``run_campaign`` to its merged ``runs.parquet`` and retained series, the local pool started inside the
    timing as ``campaign run`` starts it; the CPU time of the parent and its workers beside the wall time, which
    on a shared host says how much of the machine the row had.
    """
    import resource

    from spacemanip.campaign import load_campaign, run_campaign

    cores = os.cpu_count() or 1

    def cpu() -> float:
        return sum(
            u.ru_utime + u.ru_stime
            for u in (resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
        )

    out = {}
    for name, key in (("paper_envelope", "envelope"), ("envelope_flight", "envelope_flight")):
        campaign = load_campaign(ROOT / "campaigns" / f"{name}.toml", runs=args.envelope_runs)
        c0, t0 = cpu(), time.perf_counter()
        run_campaign(campaign, Path(scratch) / name, workers=cores, progress=False)
        wall, used = time.perf_counter() - t0, cpu() - c0
        rate = out[key] = 60 * campaign.runs / wall
        out[key + "_cpu"] = used / campaign.runs
        label = f"{'envelope' if key == 'envelope' else 'flight envelope'}, {cores} worker(s)"
        rows_out.append(
            f"{label:<30} {wall:>7.2f} s {rate:>10.0f} {rate / default_rate:>6.2f}"
            f"  ({campaign.runs} runs of campaigns/{name}.toml, × against the default case; CPU {used:.1f} s,"
            f" {used / (cores * wall):.0%} of {cores} cores: {1e3 * used / campaign.runs:.1f} ms a run, all in, which"
            f" at {QUIET_SHARE:.0%} of the cores is {60 * campaign.runs * cores * QUIET_SHARE / used:,.0f} runs/min)"
        )
    return out


def bench_design_candidate(rows_out: list[str], scratch: str, draws: int) -> dict[str, float]:
    """Row 10: one candidate of a design, judged as ``spacemanip design`` judges one: the linear loops' margins on
    the specs' grid of surfaces (``gain_design.search.linear_check``), then ``draws`` draws of the envelope flown
    with it (``campaigns/envelope_flight.toml``, the design sample's size) on all cores; each part timed, and the
    two together."""
    from spacemanip.campaign import load_campaign, run_campaign
    from spacemanip.gain_design.search import linear_check
    from spacemanip.gain_design.synthesis import Specs

    cores = os.cpu_count() or 1
    campaign = load_campaign(ROOT / "campaigns" / "envelope_flight.toml", runs=draws)
    specs = Specs()
    t0 = time.perf_counter()
    checked = linear_check(Scenario.flight(), campaign.load_gains(), specs)
    t1 = time.perf_counter()
    run_campaign(campaign, Path(scratch) / "candidate", workers=cores, progress=False)
    t2 = time.perf_counter()
    rows_out.append(
        f"10. a design candidate, the flight configuration: its linear margins on {len(specs.grid())} × "
        f"{len(specs.restitutions)} surfaces ({'met' if checked['passed'] else 'missed'}) {t1 - t0:.1f} s, then "
        f"{draws:,} draws of the envelope flown on {cores} cores {t2 - t1:.1f} s: {t2 - t0:.1f} s a candidate"
    )
    return {"candidate": t2 - t0, "linear": t1 - t0, "candidate_flight": t2 - t1}


def bench_operations(rows_out: list[str]) -> None:
    """Each closed-loop function's operations per call and per 1 ms sample of the paper's case.

    A sample of the compiled path is one ``closed_loop_period`` call (contact update, controller, first RK4
    substep) and ``n_sub - 1`` more substeps, each ending in a contact update; a Python controller's sample is
    a ``contact_update`` and ``n_sub`` substeps.  The bisection at a touchdown or lift-off is left out (rare).
    """
    s = Scenario.paper()
    robot = Robot(s.params)
    n_sub = check_run(s, s.duration, robot)
    functions = manifest()["functions"]
    suffix = "_aligned" if robot.aligned_geometry else ""
    calls = {  # per sample: compiled path, Python-controller path
        "closed_loop_period": (1, 0),
        "closed_loop_substep": (n_sub - 1, n_sub),
        "contact_update": (n_sub - 1, n_sub),
        "paper_control": (0, 1),
    }
    # a rigid sample with no joint at a stop: a step, the transition's multipliers, the foot's geometry, the controller
    rigid_calls = {"rigid_no_stops_step": 1, "rigid_no_stops_derivative": 1, "rigid_kinematics": 1, "paper_control": 1}
    rows_out.append(
        f"7. operations per sample (generated/MANIFEST.json), the paper's case: {n_sub} RK4 substep(s) per 1 ms sample"
    )
    rows_out.append(f"{'function':<28} {'general':>9} {'aligned':>9} {'calls/sample':>13} {'ops/sample':>11}")
    totals = [0, 0]
    for name, per in calls.items():
        ops = functions[name + suffix]["instructions"]
        for i, n in enumerate(per):
            totals[i] += n * ops
        rows_out.append(
            f"{name:<28} {functions[name]['instructions']:>9,} {functions[name + '_aligned']['instructions']:>9,} "
            f"{per[0]:>6} / {per[1]:<6} {per[0] * ops:>11,}"
        )
    rows_out.append(
        f"{'per sample (' + ('aligned' if suffix else 'general') + ')':<28} {'':>9} {'':>9} {'':>13} {totals[0]:>11,}"
        f"   (per-sample path with PaperController: {totals[1]:,})"
    )
    name = "closed_loop_derivative"
    rows_out.append(
        f"{name:<28} {functions[name]['instructions']:>9,} {functions[name + '_aligned']['instructions']:>9,} "
        f"{'4 / substep':>13} {'(inside)':>11}   an RK4 stage, foot touching; clear of the surface it skips the "
        "contact"
    )
    rigid_total = 0
    for name, n in rigid_calls.items():
        ops = functions[name + suffix]["instructions"]
        rigid_total += n * ops
        rows_out.append(
            f"{name:<28} {functions[name]['instructions']:>9,} {functions[name + '_aligned']['instructions']:>9,} "
            f"{n:>6} {'(rigid)':<6} {n * ops:>11,}"
        )
    rows_out.append(
        f"{'per sample, rigid contact':<28} {'':>9} {'':>9} {'':>13} {rigid_total:>11,}   (no joint at a stop; "
        "impacts and their bisection left out)"
    )
    for name, when in (
        ("rigid_step", "instead, while a stop holds a joint"),
        ("rigid_derivative", "instead, while a stop holds a joint"),
        ("rigid_impact", "per impact, with a step per bisection"),
    ):
        rows_out.append(
            f"{name:<28} {functions[name]['instructions']:>9,} {functions[name + '_aligned']['instructions']:>9,} "
            f"{'':>13} {'':>11}   {when}"
        )
    lane_ops = functions["closed_loop_period_lanes_aligned"]["instructions"]
    rows_out.append(
        f"{'closed_loop_period_lanes':<28} {'':>9} {lane_ops:>9,} {'1 / lanes':>13} {lane_ops:>11,}   "
        f"per lane: one SIMD instruction for {lanes()} runs (the contact in every stage)"
    )


def bench_derive(rows_out: list[str]) -> float:
    """``make derive``'s work (``python -m derive``) into a scratch folder, timed as a whole process."""
    with tempfile.TemporaryDirectory() as scratch:
        t0 = time.perf_counter()
        env = {**os.environ, "PYTHONHASHSEED": "0"}
        subprocess.run(
            [sys.executable, "-m", "derive", "--out", scratch], check=True, cwd=ROOT, env=env, capture_output=True
        )
        wall = time.perf_counter() - t0
    rows_out.append(f"4. make derive: {wall:.1f} s (python -m derive, whole process)")
    return wall


def bench_import(args, rows_out: list[str]) -> None:
    """``import spacemanip`` in a fresh process, beside what it cost when the run time pulled in the derivation."""

    def timed(code: str) -> float:
        runs = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, capture_output=True)
            runs.append(time.perf_counter() - t0)
        return float(np.median(runs))

    bare = timed("pass")
    now = timed("import spacemanip") - bare
    before = timed("import derive.closed_loop, spacemanip") - bare  # what importing the run time did before
    rows_out.append(
        f"5. import spacemanip: {now:.2f} s (fresh process, less the interpreter's start); with the derivation "
        f"(sympy) as the run time imported it before: {before:.2f} s ({before / now:.1f}×)"
    )


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    ap.add_argument("--batch", type=int, default=10_000, help="states per batched dynamics call")
    ap.add_argument("--repeat", type=int, default=5, help="repeats per short measurement (median)")
    ap.add_argument("--push", type=float, default=30.0, help="push duration of the closed-loop case, s")
    ap.add_argument("--runs", type=int, default=200, help="runs in the batch measurement")
    ap.add_argument("--campaign-runs", type=int, default=600, help="runs in the campaign runner's measurement")
    ap.add_argument("--envelope-runs", type=int, default=2000, help="runs of campaigns/paper_envelope.toml in row 6")
    ap.add_argument(
        "--naive-push",
        type=float,
        default=2.0,
        help="the naive baseline's push, s (its ratio is per simulated second; 30 s of it alone took 66 s)",
    )
    ap.add_argument("--candidate-draws", type=int, default=1000, help="envelope draws a design candidate flies")
    ap.add_argument("--no-baseline", action="store_true", help="skip the sympy baselines (~15 s build, ~2 min run)")
    ap.add_argument("--markdown", type=Path, help="also write the table as Markdown here (the docs' performance page)")
    args = ap.parse_args(argv)
    started = time.perf_counter()
    args.kane = None
    if not args.no_baseline:
        from tests.kane_reference import build_kane_model

        t0 = time.perf_counter()
        kane = build_kane_model(Robot().params)
        args.kane = (kane, time.perf_counter() - t0)
        gc.freeze()  # the sympy model's millions of objects out of the collector's sweeps, which every row pays for

    lines: list[str] = [f"spacemanip benchmark ({os.cpu_count()} cores); × = time relative to the compiled path", ""]
    loop = bench_closed_loop(args, lines)
    lines.append("")
    batch = bench_batch(args, lines)
    lines.append("")
    bench_dynamics(args, lines)
    lines.append("")
    derive_s = bench_derive(lines)
    lines.append("")
    bench_import(args, lines)
    lines.append("")
    campaign = bench_campaign(args, lines)
    lines.append("")
    bench_operations(lines)
    lines.append("")
    ceilings = bench_stage_costs(lines, Scenario.from_settings(push_duration=args.push), Robot(), loop)
    lines.append("")
    first = bench_first_use(lines)
    lines.append("")
    with tempfile.TemporaryDirectory() as scratch:
        candidate = bench_design_candidate(lines, scratch, args.candidate_draws)
    lines.append("")
    lines.append("targets (issue: speed):")
    lines.append(
        f"  real-time factor ≥ 300 on one core: {loop['rtf']:.0f}  {'met' if loop['rtf'] >= 300 else 'MISSED'}"
    )
    ops = manifest()["functions"]["closed_loop_period_aligned"]["instructions"]
    lines.append(
        f"    bound: one generated call per 1 ms sample, {ops:,} operations (4 RK4 stages of the 9-DOF dynamics"
        f" and the 8-point contact); {loop['per_sample'] * 1e6:.2f} µs per sample, all included"
    )
    lines.append(
        f"  real-time factor ≥ 1000 on one core (issue: speed, second stage): {loop['rtf']:.0f}  "
        f"{'met' if loop['rtf'] >= 1000 else 'MISSED'}  (per run in SIMD lanes, {lanes()} at once on the core: "
        f"{loop['rtf_lanes']:.0f})"
    )
    if ceilings:
        lines.append(
            f"    the C loop alone (no result assembled): {ceilings['rtf_loop']:.0f}; ceilings (row 8), the generated "
            f"code alone: {ceilings['rtf_generated']:.0f}, and with the contact free in every RK4 stage as well: "
            f"{ceilings['rtf_bare']:.0f}: four evaluations of the 9-DOF dynamics a sample "
            f"({ceilings['dynamics']:.0f} ns each), the contact update and the controller do not fit in 1 µs"
        )
    if "mujoco_ratio" in loop:
        r = loop["mujoco_ratio"]
        lines.append(
            f"  simulate() of the {args.push:g} s push at ≥ 10× MuJoCo's time (issue: speed, third stage): {r:.1f}×  "
            f"{'met' if r >= 10 else 'MISSED'}  ({loop['mujoco_ours']:.3f} s against {loop['mujoco']:.3f} s)"
        )
    ratio = loop["rigid_ratio"]
    lines.append(
        f"  rigid contact compiled, within 3× of the compliant loop's time (issue: speed, second stage): "
        f"{ratio:.2f}× (median of {args.repeat} pairs)  {'met' if ratio <= 3 else 'MISSED'}"
    )
    fine = loop["force_error"] <= 1e-3 and max(loop["ee_error"], loop["base_error"]) <= 1e-6
    lines.append(
        f"  accuracy against 10× finer steps, force ≤ 1e-3 N and positions ≤ 1e-6 m: {loop['force_error']:.1e} N, "
        f"{max(loop['ee_error'], loop['base_error']):.1e} m  {'met' if fine else 'MISSED'}"
    )
    if "naive_ratio" in loop:
        r = loop["naive_ratio"]
        lines.append(f"  ≥ 100× faster than the naive baseline: {r:.0f}×  {'met' if r >= 100 else 'MISSED'}")
    best = batch[batch["cores"]]
    lines.append(f"  ≥ 1000 runs/min on {batch['cores']} cores: {best:.0f}  {'met' if best >= 1000 else 'MISSED'}")
    lines.append(f"  make derive ≤ 60 s: {derive_s:.1f} s  {'met' if derive_s <= 60 else 'MISSED'}")
    lines.append(
        f"  first simulate from a fresh wheel install ≤ 5 s (issue: see it move): {first['wheel']:.1f} s  "
        f"{'met' if first['wheel'] <= 5 else 'MISSED'}"
    )
    local = max(v for k, v in campaign.items() if k.startswith("local"))
    envelope = campaign["envelope"]
    lines.append(
        f"  ≥ 10,000 runs/min on {batch['cores']} cores for campaigns/paper_envelope.toml end to end (issue: campaigns "
        f"at scale): {envelope:.0f}  {'met' if envelope >= 10_000 else 'MISSED'}"
    )
    flight = campaign["envelope_flight"] / envelope
    lines.append(
        f"  campaigns/envelope_flight.toml at ≥ 0.9× the runs/min of paper_envelope (issue: speed, third stage): "
        f"{flight:.2f}×  {'met' if flight >= 0.9 else 'MISSED'}  ({campaign['envelope_flight']:.0f} against "
        f"{envelope:.0f} runs/min; CPU a run {1e3 * campaign['envelope_flight_cpu']:.1f} against "
        f"{1e3 * campaign['envelope_cpu']:.1f} ms)"
    )
    lines.append(
        f"  a design candidate (its linear margins and {args.candidate_draws:,} draws of the envelope on "
        f"{batch['cores']} cores) ≤ 10 s (issue: speed, third stage): {candidate['candidate']:.1f} s  "
        f"{'met' if candidate['candidate'] <= 10 else 'MISSED'}  (margins {candidate['linear']:.1f} s, draws "
        f"{candidate['candidate_flight']:.1f} s)"
    )
    lines.append(
        f"  ≥ 5000 runs/min on {batch['cores']} cores through the campaign runner (issue: campaigns): {local:.0f}  "
        f"{'met' if local >= 5000 else 'MISSED'}"
    )
    lines.append(
        f"  ≥ 10,000 runs/min on {batch['cores']} cores (issue: speed, second stage), campaign runner: {local:.0f}  "
        f"{'met' if local >= 10_000 else 'MISSED'}; simulate_batch: {best:.0f}  {'met' if best >= 10_000 else 'MISSED'}"
    )
    # Row 2's plain processes are this machine's own 1 → 2 scaling, measured in this run: a shared or busy
    # host gives less than 2 with no scheduler in the way.
    own = batch["own"]
    for kind in ("local", "Dask LocalCluster"):
        rates = [v for k, v in campaign.items() if k.startswith(kind)]
        if len(rates) == 2:
            up = rates[1] / rates[0]
            lines.append(
                f"  ≥ 1.8× from 1 to {batch['cores']} workers, {kind}: {up:.2f}×  {'met' if up >= 1.8 else 'MISSED'}"
                f"  (this machine's own scaling, row 2's plain processes: {own:.2f}×; {up / own:.0%} of it)"
            )
    lines.append("")
    lines.append(f"the whole benchmark took {time.perf_counter() - started:.0f} s")
    print("\n".join(lines))
    if args.markdown is not None:
        write_markdown(args.markdown, lines, argv if argv is not None else sys.argv[1:])
    return 0


def write_markdown(path: Path, lines: list[str], argv: list[str]) -> None:
    """The table as printed, under a header that says when, where and how it was measured (the docs include it).

    Parameters
    ----------
    path
        The Markdown file.
    lines
        The table's lines.
    argv
        The arguments the benchmark ran with.
    """
    import platform

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    head = [
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {os.cpu_count()} cores "
        f"({platform.processor() or platform.machine()}, Python {platform.python_version()}), commit "
        f"`{commit.stdout.strip() or 'unknown'}`, `python -m benchmarks {' '.join(argv)}`.",
        "",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join([*head, "```text", *lines, "```", ""]), encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
