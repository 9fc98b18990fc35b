"""The force loop across a socket with injected latency, beside the tune report's delay margin.

    .venv/bin/python examples/latency_study.py [--out docs/latency.png] [--latency-ms 0 1 2 5 10 50 100 150 200]

Serves the paper's case over UDP on the loopback address once per latency (``spacemanip.hil.udp``), closes
the loop with the Python controller, and prints a Markdown table: measured peak, overshoot and verdict, and
the linear prediction from the force loop's phase margin and crossover (``gain_design``, as ``spacemanip
tune`` computes them).  Writes the figure to ``--out``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def main(out: Path = Path("docs/latency.png"), latencies_ms: tuple[float, ...] = (0, 1, 2, 5, 10, 50, 100, 150, 200)):
    """Run the study; print its table; write its figure.

    Parameters
    ----------
    out
        The figure's file.
    latencies_ms
        Delays to inject, ms (whole samples of the 1 ms sensor period).
    """
    import matplotlib.pyplot as plt

    from gain_design.loops import linear_loops, margins
    from spacemanip import Scenario
    from spacemanip.gains import load_gains
    from spacemanip.hil.latency import latency_study, plot_latency_study

    scenario, gains = Scenario.paper(), load_gains()
    loop = linear_loops(scenario, gains)["force"]
    m = margins(loop, 2 * math.pi / scenario.push_duration, 1.0 / (10.0 * scenario.push_duration))
    rows = latency_study([ms / 1e3 for ms in latencies_ms], m.pm_deg, m.w_gain_crossover, scenario, gains)
    print(
        f"force loop at k = {scenario.surface.stiffness:g} N/m: PM {m.pm_deg:.1f}°, crossover "
        f"{m.w_gain_crossover:.2f} rad/s, delay margin {m.delay_margin_s * 1e3:.0f} ms\n"
    )
    print("| latency | predicted PM | predicted overshoot | peak of the push | overshoot of the push | verdict |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        pm = f"{r['predicted_pm_deg']:.0f}°" if r["predicted_stable"] else "< 0: unstable"
        over = f"{100 * r['predicted_overshoot']:.1f} %" if r["predicted_stable"] else "—"
        verdict = "PASS" if r["passed"] else "FAIL: " + ", ".join(r["failed"])
        print(
            f"| {r['latency'] * 1e3:g} ms | {pm} | {over} | {r['peak']:.3g} N | {100 * r['overshoot']:.1f} % "
            f"| {verdict} |"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plot_latency_study(rows)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    print(f"\nwrote {out}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/latency.png"))
    ap.add_argument("--latency-ms", type=float, nargs="+", default=[0, 1, 2, 5, 10, 50, 100, 150, 200])
    a = ap.parse_args()
    main(a.out, tuple(a.latency_ms))
