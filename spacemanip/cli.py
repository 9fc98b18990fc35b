"""The ``spacemanip`` command line.

``spacemanip simulate [--config FILE.toml] [--set key=value ...] [--gains FILE] [--out FOLDER]``
runs a scenario (the paper's Section 4 case by default), prints its metrics
and the verdict, and writes plots and data.  Exit status: 0 when the verdict
passes, 1 when it fails, 2 on bad input (refused before anything runs).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["main", "parse_assignment"]


def parse_assignment(text: str) -> tuple[str, Any]:
    """``key=value`` with the value read as TOML (``1e4``, ``true``, ``[1, 2]``) or else as a string.

    Parameters
    ----------
    text
        ``key=value``.
    """
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"--set {text!r}: expected key=value")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key.strip(), parsed


def _simulate(args: argparse.Namespace) -> int:
    from spacemanip.gains import check_travel_margins, load_gains
    from spacemanip.metrics import format_metrics
    from spacemanip.results import check_output_folder
    from spacemanip.robot import Robot
    from spacemanip.scenario import Scenario
    from spacemanip.simulation import SimulationDiverged, check_run, simulate

    try:  # every input is checked here, before anything runs or is written
        overrides = dict(parse_assignment(s) for s in args.set)
        scenario = Scenario.paper(args.config, **overrides)
        gains = load_gains(args.gains) if args.gains else load_gains()
        check_travel_margins(gains, scenario.params)
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise ValueError(f"--duration: must be a finite number > 0 s, got {args.duration}")
        out = check_output_folder(args.out) if args.out is not None else None
        robot = Robot(scenario.params)
        check_run(scenario, scenario.duration if args.duration is None else args.duration, robot)
    except ValueError as exc:
        print(f"spacemanip simulate: {exc}", file=sys.stderr)
        return 2
    longest = scenario.longest_push
    if scenario.push_duration > longest:
        print(
            f"spacemanip simulate: warning: push_duration {scenario.push_duration:g} s exceeds the longest push the "
            f"linear joint's stroke allows ({longest:.3g} s, from momentum): the push will end early "
            "(stroke exhausted) and the verdict fail",
            file=sys.stderr,
        )
    try:
        result = simulate(scenario, gains=gains, duration=args.duration, robot=robot, progress=not args.quiet)
    except SimulationDiverged as exc:
        print(f"spacemanip simulate: the simulation diverged: {exc}", file=sys.stderr)
        return 1
    print(format_metrics(result.metrics))
    if out is not None:
        try:
            written = result.save(out)
        except (ValueError, FileExistsError, OSError) as exc:
            print(f"spacemanip simulate: --out: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {', '.join(str(p) for p in sorted(written))}")
    return 0 if result.metrics.get("passed") else 1


def _check_output_file(name: str | None, option: str, folder: bool = False) -> None:
    """An output file's (or ``folder``'s) place: not the other kind, under a folder we can write."""
    if name is None:
        return
    kind = "folder" if folder else "file"
    if name.strip() == "":
        raise ValueError(f"{option}: expected a {kind} name, got an empty string")
    path = Path(name)
    if path.exists() and path.is_dir() != folder:
        raise ValueError(f"{option}: {path} is a {'file' if folder else 'folder'}, not a {kind}")
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{option}: cannot write under {parent}")


def _parse_range(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        return (float(lo), float(hi if sep else lo))
    except ValueError:
        raise ValueError(f"--stiffness {text!r}: expected LOW:HIGH in N/m, e.g. 1e2:1e6") from None


def _tune(args: argparse.Namespace) -> int:
    from gain_design.report import write_gains, write_json, write_plots
    from gain_design.synthesis import design, format_report, parse_specs
    from spacemanip.gains import load_gains
    from spacemanip.scenario import Scenario

    try:
        try:
            restitutions = tuple(float(x) for x in args.restitution.split(","))
        except ValueError:
            raise ValueError(f"--restitution {args.restitution!r}: expected numbers separated by commas") from None
        specs = parse_specs(dict(parse_assignment(s) for s in args.spec), _parse_range(args.stiffness), restitutions)
        scenario = Scenario.paper(args.config)
        base = load_gains(args.gains) if args.gains else load_gains()
        _check_output_file(args.out, "--out")
        _check_output_file(args.json, "--json")
        _check_output_file(args.plots, "--plots", folder=True)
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
        from gain_design.synthesis import pitch_inertia_of

        for p in write_plots(d, Path(args.plots), pitch_inertia_of(scenario, base), scenario):
            print(f"wrote {p}")
    return 0 if d.passed else 1


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``spacemanip`` console script.

    Parameters
    ----------
    argv
        The arguments (``sys.argv[1:]`` when None).
    """
    ap = argparse.ArgumentParser(prog="spacemanip", description="Force control of a free-floating space manipulator.")
    sub = ap.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="run a closed-loop scenario (default: the paper's Section 4 case)")
    sim.add_argument("--config", type=Path, help="TOML file of scenario keys and robot parameter sections")
    sim.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a dotted key, e.g. surface.stiffness=1e5 or main_body.mass=300",
    )
    sim.add_argument("--gains", type=Path, help="gains TOML file (default: the designed gains of data/gains.toml)")
    sim.add_argument("--duration", type=float, help="simulated time, s (default: the scenario's)")
    sim.add_argument("--out", help="folder for timeseries.csv, run.json and the plots")
    sim.add_argument("--quiet", action="store_true", help="no progress line")
    tune = sub.add_parser("tune", help="choose the PI/PD gains and report stability margins over the surface grid")
    tune.add_argument("--config", type=Path, help="TOML file of scenario keys and robot parameter sections")
    tune.add_argument("--stiffness", default="1e2:1e6", help="surface stiffness range LOW:HIGH, N/m (default 1e2:1e6)")
    tune.add_argument(
        "--restitution",
        default="0.3,0.9",
        help="surface restitutions (its damping), comma-separated (default 0.3,0.9)",
    )
    tune.add_argument("--spec", action="append", default=[], metavar="KEY=VALUE", help="a requirement, e.g. gm_db=6")
    tune.add_argument("--gains", type=Path, help="starting gains (damping and hold gains are kept from it)")
    tune.add_argument("--check", action="store_true", help="only check --gains (or the defaults), choose nothing")
    tune.add_argument("--out", help="write the gains TOML here")
    tune.add_argument("--json", help="write the full report (open loops and margins) here")
    tune.add_argument("--plots", help="folder for the Bode and Nyquist plots")
    args = ap.parse_args(argv)
    try:
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "tune":
            return _tune(args)
    except KeyboardInterrupt:
        print(f"spacemanip {args.command}: interrupted; nothing written", file=sys.stderr)
        return 130
    except RuntimeError as exc:  # the machine: no compiler, a cache that cannot be used, a failed build
        print(f"spacemanip {args.command}: {exc}", file=sys.stderr)
        return 2
    return 2


if __name__ == "__main__":
    sys.exit(main())
