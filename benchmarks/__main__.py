"""``make bench``: speed of the generated model, side by side with baselines, in one run.

Rows: the compiled C library (ctypes), the serialized CasADi functions, and a
sympy baseline written as a user of ``sympy.physics.mechanics`` would
(Kane's method, ``lambdify(cse=True)``, ``numpy.linalg.solve``).  Times are
medians of repeated runs; ratios are against the compiled path.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from spacemanip import Robot  # noqa: E402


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


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    ap.add_argument("--batch", type=int, default=10_000, help="states per batched call")
    ap.add_argument("--repeat", type=int, default=7, help="repeats per measurement (median)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the sympy baseline (it takes ~20 s to build)")
    args = ap.parse_args(argv)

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
    if not args.no_baseline:
        from tests.kane_reference import build_kane_model

        t0 = time.perf_counter()
        kane = build_kane_model(compiled.params)
        build = time.perf_counter() - t0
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
    print(f"spacemanip benchmark: batch of {args.batch} states, median of {args.repeat}")
    print(f"{'function':<18} {'path':<34} {'per call':>11} {'×':>7} {'batched/state':>14} {'×':>7}")
    for fn, label, call, batch in rows:
        c0, b0 = base[fn]
        print(
            f"{fn:<18} {label:<34} {call * 1e6:>8.2f} µs {call / c0:>7.1f} {batch * 1e6:>11.3f} µs {batch / b0:>7.1f}"
        )
    print("× = time relative to the compiled path (higher is slower).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
