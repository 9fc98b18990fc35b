"""``spacemanip tune``: the gain design's subcommand, which the command line finds by its entry point.

``pyproject.toml`` names :func:`register` in the ``spacemanip.commands``
group (:data:`spacemanip.cli.COMMANDS`): the command line adds what the
packages above it register, and never imports them, so the gain design
(which imports the run time) and the run time's command line are in no
circle.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from spacemanip.cli import add_command, check_output_file, parse_assignment, preset_scenario
from spacemanip.config.gains import load_gains

__all__ = ["register", "tune"]

EXAMPLES = """examples:
  spacemanip tune --check                                the default gains' margins and nonlinear verdict
  spacemanip tune --stiffness 1e3:1e5 --spec gm_db=8 --out my_gains.toml --plots out/tune"""


def register(sub) -> None:
    """Add ``tune`` to the command line's subcommands (its options, examples and handler, :func:`tune`).

    Parameters
    ----------
    sub
        The command line's subparsers (``add_subparsers``).
    """
    what = "choose the PI/PD gains and report stability margins over the surface grid"
    parser = add_command(sub, "tune", what, EXAMPLES)
    parser.add_argument("--config", type=Path, help="TOML file of scenario keys and robot parameter sections")
    parser.add_argument(
        "--preset", choices=("paper", "flight"), default="paper", help="the case and its gains: paper or flight"
    )
    parser.add_argument(
        "--stiffness", default="1e2:1e6", help="surface stiffness range LOW:HIGH, N/m (default 1e2:1e6)"
    )
    parser.add_argument(
        "--restitution",
        default="0.3,0.9",
        help="surface restitutions (its damping), comma-separated (default 0.3,0.9)",
    )
    parser.add_argument("--spec", action="append", default=[], metavar="KEY=VALUE", help="a requirement, e.g. gm_db=6")
    parser.add_argument("--gains", type=Path, help="starting gains (damping and hold gains are kept from it)")
    parser.add_argument("--check", action="store_true", help="only check --gains (or the defaults), choose nothing")
    parser.add_argument("--out", help="write the gains TOML here")
    parser.add_argument("--json", help="write the full report (open loops and margins) here")
    parser.add_argument("--plots", help="folder for the Bode and Nyquist plots")
    parser.set_defaults(handler=tune)


def _parse_range(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        return (float(lo), float(hi if sep else lo))
    except ValueError:
        raise ValueError(f"--stiffness {text!r}: expected LOW:HIGH in N/m, e.g. 1e2:1e6") from None


def tune(args: argparse.Namespace) -> int:
    """Run ``spacemanip tune``: the design (or ``--check``), its report, the files asked for; the exit status.

    Parameters
    ----------
    args
        The parsed command line.
    """
    # Here, not at the top: the design imports python-control and matplotlib (about 3.5 s), which registering
    # the subcommand (every command line's start) must not pay.
    from spacemanip.gain_design.report import write_gains, write_json, write_plots
    from spacemanip.gain_design.synthesis import design, format_report, parse_specs, pitch_inertia_of

    try:
        try:
            restitutions = tuple(float(x) for x in args.restitution.split(","))
        except ValueError:
            raise ValueError(f"--restitution {args.restitution!r}: expected numbers separated by commas") from None
        specs = parse_specs(dict(parse_assignment(s) for s in args.spec), _parse_range(args.stiffness), restitutions)
        scenario, preset_gains = preset_scenario(args.preset, args.config, {})
        base = load_gains(args.gains or preset_gains)
        check_output_file(args.out, "--out")
        check_output_file(args.json, "--json")
        check_output_file(args.plots, "--plots", folder=True)
    except ValueError as exc:
        print(f"spacemanip tune: {exc}", file=sys.stderr)
        return 2
    n = specs.stiffness_points * len(specs.restitutions)
    print(f"tuning over {n} surfaces, {specs.stiffness[0]:.3g} to {specs.stiffness[1]:.3g} N/m ...", file=sys.stderr)
    d = design(scenario, base, specs, choose=not args.check, progress=True)
    print(format_report(d))
    if args.out is not None:
        write_gains(d, Path(args.out))
        print(f"wrote {args.out}")
    if args.json is not None:
        write_json(d, Path(args.json))
        print(f"wrote {args.json}")
    if args.plots is not None:
        for p in write_plots(d, Path(args.plots), pitch_inertia_of(scenario, base), scenario):
            print(f"wrote {p}")
    return 0 if d.passed else 1
