"""``spacemanip tune``: the gain design's subcommand, which the command line finds by its entry point.

``pyproject.toml`` names :func:`register` in the ``spacemanip.commands``
group (:data:`spacemanip.cli.COMMANDS`): the command line adds what the
packages above it register, and never imports them, so the gain design
(which imports the run time) and the run time's command line are in no
circle.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from spacemanip.cli import add_command, check_output_file, parse_assignment, preset_scenario

__all__ = ["design", "register", "register_design", "tune"]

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
    from spacemanip.gain_design.physical_limits import nonlinear_reasons
    from spacemanip.gain_design.report import write_gains, write_json, write_plots
    from spacemanip.gain_design.synthesis import design, format_report, parse_specs, pitch_inertia_of

    try:
        try:
            restitutions = tuple(float(x) for x in args.restitution.split(","))
        except ValueError:
            raise ValueError(f"--restitution {args.restitution!r}: expected numbers separated by commas") from None
        specs = parse_specs(dict(parse_assignment(s) for s in args.spec), _parse_range(args.stiffness), restitutions)
        scenario = preset_scenario(args.preset, args.config, {}, args.gains)
        base = scenario.gains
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
    reasons = nonlinear_reasons(scenario, d.points)
    if reasons:
        print("why the nonlinear verdict fails (what no gains can change):")
        print("\n".join(f"  - {r}" for r in reasons))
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


DESIGN_EXAMPLES = """examples:
  spacemanip design paper_envelope --out out/design                 the default space, budget and samples
  spacemanip design paper_envelope --budget 24 --design-runs 200 --validation-runs 1000 --out out/quick
  spacemanip design my_envelope.toml --design my_space.toml --set main_body.mass=110 --out out/light
exit status: 0 certified (the lower bound reaches --target), 1 not (the report says which entry fails and why),
2 refused input"""


def register_design(sub) -> None:
    """Add ``design`` to the command line's subcommands (:func:`design`).

    Parameters
    ----------
    sub
        The command line's subparsers (``add_subparsers``).
    """
    what = "find the gains and the passive mechanism that keep the verdict over an envelope, and certify them"
    parser = add_command(sub, "design", what, DESIGN_EXAMPLES)
    parser.add_argument("envelope", help="a campaign file (its dispersions and [design] table) or a shipped one's name")
    parser.add_argument("--design", type=Path, help="a design file ([design]) in place of the campaign file's own")
    parser.add_argument("--config", type=Path, help="TOML file of scenario keys and robot parameter sections")
    parser.add_argument("--preset", choices=("paper", "flight"), default="paper", help="the base configuration")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting over the base")
    parser.add_argument("--gains", type=Path, help="the base gains (the search starts there)")
    parser.add_argument("--spec", action="append", default=[], metavar="KEY=VALUE", help="a linear spec, as tune's")
    parser.add_argument("--stiffness", help="the linear grid's LOW:HIGH, N/m (default: the envelope's stiffness range)")
    parser.add_argument("--restitution", default="0.3,0.9", help="the linear grid's restitutions (default 0.3,0.9)")
    parser.add_argument("--budget", type=int, help="candidates flown over the design sample (default 96)")
    parser.add_argument("--design-runs", type=int, help="draws of the design sample (default 1000)")
    parser.add_argument("--validation-runs", type=int, help="draws of the validation sample (default 5000)")
    parser.add_argument("--seed", type=int, help="the design sample's and the search's seed (default 1)")
    parser.add_argument("--validation-seed", type=int, help="the validation sample's seed (default seed + 1)")
    parser.add_argument("--target", type=float, help="the lower confidence bound to certify (default 0.99)")
    parser.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    parser.add_argument("--scheduler", help="a Dask scheduler for the campaigns: tcp://HOST:PORT or local:N")
    parser.add_argument("--out", required=True, help="the design folder (created; the same command resumes it)")
    parser.add_argument(
        "--quiet", action="store_true", help="no progress lines on the terminal (design.log keeps them)"
    )
    parser.set_defaults(handler=design)


def design(args: argparse.Namespace) -> int:
    """Run ``spacemanip design``: the requirement checked whole, the search, the certificate, the report.

    Parameters
    ----------
    args
        The parsed command line.
    """
    missing = [m for m in ("cma", "control") if importlib.util.find_spec(m) is None]
    if missing:
        print(f"spacemanip design: needs {' and '.join(missing)}: pip install 'spacemanip[design]'", file=sys.stderr)
        return 2
    # Here, not at the top: the search imports the campaign engine (pandas, pyarrow) and python-control, which
    # registering the subcommand must not pay.
    from spacemanip.config.scenario import GAINS_KEY, SCENARIO_FILES, flight_settings
    from spacemanip.config.schema import dotted
    from spacemanip.config.toml_reader import read_toml
    from spacemanip.gain_design.design_report import write_design, write_impossible
    from spacemanip.gain_design.requirement import load_requirement
    from spacemanip.gain_design.search import DesignImpossible, design_configuration

    try:
        if args.workers is not None and not 1 <= args.workers <= 256:
            raise ValueError(f"--workers: expected 1 to 256 processes, got {args.workers}")
        if args.scheduler is not None:
            from spacemanip.campaign.runner import check_scheduler_address  # the campaign engine: only when asked

            check_scheduler_address(args.scheduler)
        try:
            restitutions = tuple(float(x) for x in args.restitution.split(","))
        except ValueError:
            raise ValueError(f"--restitution {args.restitution!r}: expected numbers separated by commas") from None
        if args.preset == "flight" and args.config is not None:
            raise ValueError("--config with --preset flight: set changes with --set, or copy them into the file")
        base = flight_settings() if args.preset == "flight" else {}
        if args.config is not None:
            tables = read_toml(args.config)
            tables.pop(GAINS_KEY, None)  # the file's gains are the configuration's, below
            base.update(dotted(tables, SCENARIO_FILES))
        assigned = dict(parse_assignment(s) for s in args.set)
        # The configuration's own gains (the preset's, the --config file's gains key, data/gains.toml's), or --gains.
        gains = preset_scenario(args.preset, args.config, {}, args.gains).gains
        stiffness = _parse_range(args.stiffness) if args.stiffness else None
        specs = {
            "items": dict(parse_assignment(s) for s in args.spec),
            "stiffness": stiffness,
            "restitutions": restitutions,
        }
        overrides = {
            "budget": args.budget,
            "design_runs": args.design_runs,
            "validation_runs": args.validation_runs,
            "seed": args.seed,
            "validation_seed": args.validation_seed,
            "target": args.target,
        }
        command = "spacemanip design " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["design"] else ""
        req = load_requirement(args.envelope, args.design, base, assigned, gains, specs, overrides, command)
        check_output_file(args.out, "--out", folder=True)
    except (ValueError, FileNotFoundError) as exc:
        print(f"spacemanip design: {exc}", file=sys.stderr)
        return 2
    try:
        result = design_configuration(req, args.out, args.workers, args.scheduler, args.quiet)
    except DesignImpossible as exc:
        report = write_impossible(Path(args.out), req, exc)
        print(f"spacemanip design: {exc.entry}: {exc}", file=sys.stderr)
        print(f"wrote {report}")
        print("verdict: IMPOSSIBLE")
        return 1
    except ValueError as exc:  # a folder that holds another design
        print(f"spacemanip design: {exc}", file=sys.stderr)
        return 2
    report = write_design(result)
    c = result.certificate
    print(
        f"{c['passed']} of {c['feasible']} feasible validation draws pass ({100 * c['pass_rate']:.2f} %); "
        f"one-sided 95 % lower bound {100 * c['lower_bound']:.2f} % (target {100 * req.target:g} %); "
        f"every limit at 80 %: {100 * c['strict_pass_rate']:.2f} %"
    )
    for name in ("scenario.toml", "gains.toml", "design.json"):
        print(f"wrote {Path(args.out) / name}")
    print(f"wrote {report}")
    if not result.certified:
        print("verdict: NOT CERTIFIED (the report says which entry fails, where, and why)")
        return 1
    print("verdict: CERTIFIED")
    return 0
