"""The ``spacemanip`` command line.

``spacemanip simulate [--config FILE.toml] [--set key=value ...] [--gains FILE] [--out FOLDER]``
runs a scenario (the paper's Section 4 case by default), prints its metrics
and the verdict, and writes plots and data.  ``spacemanip hil`` takes the same
options and runs the case in real time (the paper's Section 5), with its
timing; ``spacemanip animate RUN`` writes a saved run's 3D replay.  Exit
status: 0 when the verdict passes, 1 when it fails, 2 on bad input (refused
before anything runs), 3 on an internal error (a bug, said in one line;
``SPACEMANIP_TRACEBACK=1`` shows its traceback).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tomllib
from importlib.metadata import entry_points, version
from pathlib import Path
from typing import Any

import numpy as np

from spacemanip.config.gains import check_travel_margins
from spacemanip.config.keys import format_keys, key_reference
from spacemanip.config.scenario import PRESETS, Scenario, preset_file
from spacemanip.errors import SimulationDiverged
from spacemanip.outcome.metrics import format_metrics
from spacemanip.outcome.results import Result, check_output_folder
from spacemanip.run.case import prepare
from spacemanip.run.simulation import simulate

__all__ = ["COMMANDS", "EXTRAS", "add_command", "build_parser", "check_output_file", "main", "parse_assignment"]

#: The entry-point group through which a package above this one adds a subcommand: ``spacemanip tune`` is
#: spacemanip.gain_design's (``pyproject.toml``), so that this module never imports the gain design, which
#: imports the run time: no package-level cycle.  Each entry point is ``register(subparsers)``.
COMMANDS = "spacemanip.commands"
#: The optional extras (``pyproject.toml``'s optional-dependencies) by the module each brings: a command that
#: needs one that is not installed says in one line which extra to install, and exits 2.
EXTRAS = {"control": "tune", "SALib": "campaign", "dask": "dask", "distributed": "dask", "fmpy": "fmu"}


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


def preset_scenario(preset: str, config: Path | None, overrides: dict[str, Any], gains: Path | None = None) -> Scenario:
    """The configuration ``--preset``, ``--config``, ``--set`` and ``--gains`` ask for: robot, case and gains.

    The same words give the same configuration as the API: ``--preset flight`` is :meth:`Scenario.flight`,
    ``--config FILE`` is ``Scenario.from_settings(FILE)`` (with the gains its ``gains`` key names), each flying its
    own gains unless ``--gains`` names others.

    Parameters
    ----------
    preset
        A preset's name (:data:`spacemanip.config.scenario.PRESETS`): ``"paper"`` or ``"flight"``.
    config, overrides
        ``--config`` and ``--set``: over the preset's settings (a config file with the flight preset is refused).
    gains
        ``--gains``: a gains file in place of the configuration's own.
    """
    if config is not None and preset != "paper":
        raise ValueError(f"--config with --preset {preset}: set changes with --set, or copy them into the file")
    if config is not None:
        return Scenario.from_settings(config, gains, **overrides)
    return Scenario.from_settings(preset_file(preset), gains, **overrides)


def _case(args: argparse.Namespace, command: str):
    """The prepared case (:func:`spacemanip.run.case.prepare`) and output folder ``simulate``/``hil`` were asked for;
    None when refused.

    Every input is checked here, before anything runs or is written, and only here: the case is then run as is.
    """

    try:
        overrides = dict(parse_assignment(s) for s in args.set)
        scenario = preset_scenario(args.preset, args.config, overrides, args.gains)
        gains = scenario.gains
        check_travel_margins(gains, scenario.params)
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise ValueError(f"--duration: must be a finite number > 0 s, got {args.duration}")
        if command == "hil":
            _check_hil_options(args)
        if args.csv and args.out is None:
            raise ValueError("--csv: writes the series beside the run's record, so it needs --out")
        out = check_output_folder(args.out) if args.out is not None else None
        case = prepare(scenario, gains, args.duration)
    except ValueError as exc:
        print(f"spacemanip {command}: {exc}", file=sys.stderr)
        return None
    longest = scenario.longest_push
    if scenario.push_duration > longest:
        print(
            f"spacemanip {command}: warning: push_duration {scenario.push_duration:g} s exceeds the longest push the "
            f"linear joint's stroke allows ({longest:.3g} s, from momentum): the push will end early "
            "(stroke exhausted) and the verdict fail",
            file=sys.stderr,
        )
    return case, out


def _check_hil_options(args: argparse.Namespace) -> None:
    """``hil``'s own options, in range before anything runs: ports, the injected latency, one mode at a time."""
    from spacemanip.hil.udp import MAX_LATENCY, check_port  # the hil layer, only when hil runs

    if args.connect is not None and args.plant_only:
        raise ValueError("--connect and --plant-only: one process is the plant, the other its controller")
    # Every option acts or is refused: those of one mode are refused in another, where they would do nothing.
    for option, value in (
        ("--port", args.port),
        ("--latency-ms", args.latency_ms),
        ("--sample-timeout-ms", args.sample_timeout_ms),
    ):
        if value is not None and not args.plant_only:
            raise ValueError(f"{option}: acts with --plant-only only (the plant served over UDP)")
    if args.wait is not None and args.connect is None and not args.plant_only:
        raise ValueError("--wait: acts with --plant-only or --connect only (the time to wait for the other side)")
    if args.connect is not None and args.out is not None:
        raise ValueError("--out with --connect: the controller records nothing; give --out to the --plant-only side")
    if args.connect is not None and args.csv:
        raise ValueError("--csv with --connect: the controller records nothing; give it to the --plant-only side")
    args.port = 0 if args.port is None else args.port
    args.latency_ms = 0.0 if args.latency_ms is None else args.latency_ms
    args.wait = 10.0 if args.wait is None else args.wait
    args.sample_timeout_ms = 20.0 if args.sample_timeout_ms is None else args.sample_timeout_ms
    check_port(args.port, "--port", free=True)
    if args.connect is not None:
        check_port(args.connect, "--connect", free=False)
    if not (math.isfinite(args.latency_ms) and 0.0 <= args.latency_ms <= MAX_LATENCY * 1e3):
        raise ValueError(f"--latency-ms: must be within [0, {MAX_LATENCY * 1e3:g}] ms, got {args.latency_ms}")
    if not (math.isfinite(args.sample_timeout_ms) and 0.0 < args.sample_timeout_ms <= 60e3):
        raise ValueError(f"--sample-timeout-ms: must be within (0, 60000] ms, got {args.sample_timeout_ms}")
    if not (math.isfinite(args.wait) and 0.0 < args.wait <= 3600.0):
        raise ValueError(f"--wait: must be within (0, 3600] s, got {args.wait}")


def _simulate(args: argparse.Namespace) -> int:

    asked = _case(args, "simulate")
    if asked is None:
        return 2
    case, out = asked
    try:
        result = simulate(case, progress=not args.quiet)
    except SimulationDiverged as exc:
        print(f"spacemanip simulate: the simulation diverged: {exc}", file=sys.stderr)
        return 1
    print(format_metrics(result.metrics, result.verdict, everything=args.all))
    return _save(result, out, "simulate", csv=args.csv)


def _save(result, out, command: str, extra=None, csv: bool = False) -> int:
    """Write ``result`` (and ``extra``: name → figure, sealed with it) into ``out``; the exit status by its verdict."""
    if out is not None:
        try:
            written = result.save(out, csv=csv, figures=extra)
        except (ValueError, FileExistsError, OSError) as exc:
            print(f"spacemanip {command}: --out: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {', '.join(str(p) for p in sorted(written))}")
    return 0 if result.verdict.passed else 1


def _hil(args: argparse.Namespace) -> int:

    # The hil layer, imported when its subcommand runs.
    from spacemanip.hil.realtime import plot_against_offline, run_realtime, timing_of
    from spacemanip.hil.udp import run_controller, serve_plant

    asked = _case(args, "hil")
    if asked is None:
        return 2
    case, out = asked
    if args.connect is not None:
        try:
            ran = run_controller(args.connect, case.scenario, case.gains, timeout=args.wait)
        except (ValueError, TimeoutError) as exc:
            print(f"spacemanip hil: {exc}", file=sys.stderr)
            return 2
        why = ", ".join(f"{n} {reason}" for reason, n in sorted(ran.by_reason.items()))
        print(
            f"controller: {ran.sent} commands sent; {ran.refused} packets refused{f' ({why})' if why else ''}; "
            "the plant said BYE"
        )
        return 0
    if args.plant_only:
        try:
            run = serve_plant(
                args.port,
                case,
                latency=args.latency_ms / 1e3,
                sample_timeout=args.sample_timeout_ms / 1e3,
                connect_timeout=args.wait,
                ready=lambda port: print(f"plant: serving on udp://127.0.0.1:{port}", flush=True),
            )
        except (ValueError, TimeoutError) as exc:
            print(f"spacemanip hil: {exc}", file=sys.stderr)
            return 2
        print(format_metrics(run.result.metrics, run.result.verdict, everything=args.all))
        wd = "never" if run.watchdog_t is None else f"at t = {run.watchdog_t:.3f} s"
        why = ", ".join(f"{n} {reason}" for reason, n in sorted(run.by_reason.items()))
        print(
            f"wire: {run.held} samples held the last command, {run.refused} packets refused"
            f"{f' ({why})' if why else ''}, watchdog {wd}"
        )
        return _save(run.result, out, "hil", csv=args.csv)
    try:
        result = run_realtime(case, progress=not args.quiet)
        offline = simulate(case)
    except SimulationDiverged as exc:
        print(f"spacemanip hil: the simulation diverged: {exc}", file=sys.stderr)
        return 1
    print(format_metrics(result.metrics, result.verdict, everything=args.all))
    print(timing_of(result).summary())
    same = all(np.array_equal(getattr(result, k), getattr(offline, k)) for k in ("q", "z", "force"))
    print(f"  trajectory            {'the offline run' if same else 'DIFFERS from the offline run'}, bit for bit")
    return _save(result, out, "hil", {"realtime_vs_offline.png": plot_against_offline(result, offline)}, args.csv)


def check_output_file(name: str | None, option: str, folder: bool = False) -> None:
    """Refuse an output file's (or ``folder``'s) place unless it is not the other kind, under a folder we can write.

    Parameters
    ----------
    name
        The option's value (None: not given, nothing to check).
    option
        The option, named in the error.
    folder
        Whether it names a folder.

    Raises
    ------
    ValueError
        Naming the option.
    """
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


def _campaign(args: argparse.Namespace) -> int:
    # Here, not at the top: the campaign package imports pandas and pyarrow (1 to 2 s), which no other command needs.
    from spacemanip.campaign import load_campaign, rerun, run_campaign, write_report

    try:
        if args.action == "run":
            if args.workers is not None and not 1 <= args.workers <= 256:
                raise ValueError(f"--workers: expected 1 to 256 processes, got {args.workers}")
            campaign = load_campaign(args.file, runs=args.runs, seed=args.seed)
            results = Path(args.out) if args.out else Path("out") / "campaigns" / Path(args.file).stem
            task = {} if args.task is None else {"task": args.task}
            store = run_campaign(campaign, results, workers=args.workers, scheduler=args.scheduler, **task)
            n, passed = store.summary()
            print(f"{n} runs, {passed} passed: {results / 'runs.parquet'}")
            return 0
        if args.action == "rerun":
            if args.animate and not args.out:
                raise ValueError("--animate needs --out (the folder the replay goes into)")
            result = rerun(args.results, args.run, args.out)
        else:
            report = write_report(args.results, against=args.against)
    except (ValueError, FileNotFoundError) as exc:
        print(f"spacemanip campaign {args.action}: {exc}", file=sys.stderr)
        return 2
    except SimulationDiverged as exc:  # rerun of a run that diverged: its row records it too
        print(f"spacemanip campaign rerun: run {args.run} diverged: {exc}", file=sys.stderr)
        return 1
    if args.action == "report":
        print(f"wrote {report}")
        return 0

    print(format_metrics(result.metrics, result.verdict, everything=args.all))
    if result.reproduced:
        print(f"run {args.run}: its stored seed and inputs are the campaign's; its row reproduced bit for bit")
    else:
        print(f"run {args.run}: NOT reproduced bit for bit: " + "; ".join(result.differences[:5]))
    if args.out:
        print(f"wrote {args.out}")
        if args.animate:
            print(f"wrote {result.animate(Path(args.out) / 'replay.html', title=f'campaign run {args.run}')}")
    return 0 if result.verdict.passed and result.reproduced else 1


def _keys(args: argparse.Namespace) -> int:

    try:
        print(format_keys(key_reference(args.section)))
    except ValueError as exc:
        print(f"spacemanip {exc}", file=sys.stderr)
        return 2
    return 0


def _animate(args: argparse.Namespace) -> int:

    from spacemanip.view.replay.video import ffmpeg_executable  # the replay's layer, only when animate runs

    folder = Path(args.run)
    try:
        series = ("timeseries.parquet", "timeseries.csv")
        if not (folder / "run.json").is_file() or not any((folder / name).is_file() for name in series):
            raise ValueError(f"{folder} is not a run's folder (no run.json and timeseries.parquet; see simulate --out)")
        out = Path(args.out) if args.out else folder / "replay.html"
        if out.suffix.lower() != ".html":
            raise ValueError(f"--out: {out.name} must end in .html")
        check_output_file(str(out), "--out")
        video = None
        if args.video is not None:
            video = Path(args.video) if args.video else folder / ("replay.mp4" if ffmpeg_executable() else "replay.gif")
            if video.suffix.lower() not in (".mp4", ".gif"):
                raise ValueError(f"--video: {video.name} must end in .mp4 or .gif")
            check_output_file(str(video), "--video")
        result = Result.load(folder)
    except (ValueError, KeyError, OSError) as exc:
        print(f"spacemanip animate: {exc}", file=sys.stderr)
        return 2
    try:
        print(f"wrote {result.animate(out)}")
        if video is not None:
            print(f"wrote {result.animate(video)}")
    except (ValueError, OSError) as exc:
        print(f"spacemanip animate: {exc}", file=sys.stderr)
        return 2
    return 0


# Two examples per subcommand, shown under its --help.
_EXAMPLES = {
    "simulate": """examples:
  spacemanip simulate --out out/paper                    the paper's Section 4 case, plots and data in out/paper
  spacemanip simulate --set surface.stiffness=1e3 --set desired_force=5 --set surface.inclination_deg=20
every key, its unit, default and bound: spacemanip keys (files: spacemanip/data/scenario.toml, paper.toml)""",
    "hil": """examples:
  spacemanip hil --out out/hil                           real time, with timing.csv and the offline run beside it
  spacemanip hil --plant-only --port 47011 &  spacemanip hil --connect 47011   the plant and a controller over UDP""",
    "campaign": """examples:
  spacemanip campaign run paper_envelope --runs 40 --out out/envelope   a packaged campaign, by name
  spacemanip campaign report out/envelope                out/envelope/report/report.md and its plots""",
    "run": """examples:
  spacemanip campaign run paper_envelope --runs 40 --out out/envelope   a packaged campaign (spacemanip keys: its keys)
  spacemanip campaign run my_campaign.toml --scheduler tcp://HOST:8786 a file of your own, on a Dask cluster""",
    "rerun": """examples:
  spacemanip campaign rerun out/envelope --run 17 --out out/run17   one run again, bit for bit, with Fig. 3/4
  spacemanip campaign rerun out/envelope --run 3 --all               every metric of run 3""",
    "report": """examples:
  spacemanip campaign report out/envelope
  spacemanip campaign report out/improved --against out/envelope     two campaigns side by side""",
    "animate": """examples:
  spacemanip animate out/paper                           out/paper/replay.html: open it in any browser, no server
  spacemanip animate out/paper --video out/paper/replay.mp4   a video for slides (MP4, or GIF with no ffmpeg)""",
    "keys": """examples:
  spacemanip keys                                        every scenario, robot and gain key
  spacemanip keys surface                                the surface's keys only (groups: scenario, robot, gains)""",
}


def add_command(sub, name: str, help: str, examples: str | None = None) -> argparse.ArgumentParser:
    """A subcommand's parser, its ``help`` as its description and its ``examples`` under its ``--help``.

    Parameters
    ----------
    sub
        The subparsers it joins (``add_subparsers``).
    name
        The subcommand.
    help
        One line: what it does.
    examples
        Two examples (default: this module's for ``name``).
    """
    epilog = examples if examples is not None else _EXAMPLES[name]
    return sub.add_parser(
        name, help=help, description=help, epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter
    )


class OneLineParser(argparse.ArgumentParser):
    """argparse's parser whose usage errors are one line, as every other refusal is (exit 2)."""

    def error(self, message: str):
        """Print ``PROG: error: MESSAGE (see PROG --help)`` on one line and exit 2.

        Parameters
        ----------
        message
            argparse's message.
        """
        text = " ".join(message.split())
        _write(sys.stderr, f"{self.prog}: error: {text} (see {self.prog} --help)\n")
        raise SystemExit(2)


def _write(stream, text: str) -> bool:
    """Write ``text`` to ``stream`` (a closed or full one: False, never an exception)."""
    try:
        if stream is None:
            return False
        stream.write(text)
        stream.flush()
        return True
    except (OSError, ValueError):
        return False


class _Guarded:
    """A standard stream that a closed descriptor or a full device cannot turn into a failed run: writes that
    fail are dropped, and remembered (``failed``) for a command whose only output is the stream."""

    def __init__(self, stream):
        self.stream, self.failed = stream, False

    def write(self, text: str) -> int:
        if not _write(self.stream, text):
            self.failed = True
        return len(text)

    def flush(self) -> None:
        try:
            if self.stream is not None:
                self.stream.flush()
        except (OSError, ValueError):
            self.failed = True

    def isatty(self) -> bool:
        try:
            return self.stream is not None and self.stream.isatty()
        except (OSError, ValueError):
            return False

    def fileno(self) -> int:
        if self.stream is None:
            raise OSError("the stream is closed")
        return self.stream.fileno()

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser: every subcommand, its options and its examples (what ``--help`` shows)."""
    ap = OneLineParser(prog="spacemanip", description="Force control of a free-floating space manipulator.")
    ap.add_argument("--version", action="version", version=f"%(prog)s {version('spacemanip')}")
    sub = ap.add_subparsers(dest="command", required=True)
    sim = add_command(sub, "simulate", "run a closed-loop scenario (default: the paper's Section 4 case)")
    sim.add_argument(
        "--config",
        type=Path,
        help="TOML file of scenario keys and robot parameter sections; its gains = FILE key names its gains",
    )
    sim.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default="paper",
        help="the case and its gains: the paper's (default) or the flight configuration (data/flight.toml)",
    )
    sim.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a dotted key, e.g. surface.stiffness=1e5 or main_body.mass=300 (every key: spacemanip keys)",
    )
    sim.add_argument(
        "--gains",
        type=Path,
        help="gains TOML file (default: the configuration's own: the preset's, --config's gains, else data/gains.toml)",
    )
    sim.add_argument("--duration", type=float, help="simulated time, s (default: the scenario's)")
    sim.add_argument("--out", help="folder for timeseries.parquet, run.json (sealed) and the plots")
    sim.add_argument("--csv", action="store_true", help="with --out: the series as timeseries.csv too")
    sim.add_argument("--quiet", action="store_true", help="no progress line")
    sim.add_argument("--all", action="store_true", help="print every metric, not only those that matter")
    hil = add_command(sub, "hil", "run a scenario in real time (plant and controller paced by the wall clock)")
    for action in sim._actions[1:]:  # the same options as simulate (every one but --help)
        hil._add_action(action)
    hil.add_argument("--plant-only", action="store_true", help="serve the plant over UDP on 127.0.0.1 (lockstep)")
    hil.add_argument("--port", type=int, help="with --plant-only: the UDP port (default: any free one)")
    hil.add_argument("--latency-ms", type=float, help="with --plant-only: delay the commands, ms (default 0)")
    hil.add_argument(
        "--sample-timeout-ms",
        type=float,
        help="with --plant-only: ms a sample waits for its command before holding the last one (default 20)",
    )
    hil.add_argument("--connect", type=int, metavar="PORT", help="be the controller of a plant served on PORT")
    hil.add_argument(
        "--wait", type=float, help="s to wait for the other side (the controller's HELLO, the plant's; default 10)"
    )
    for command in sorted(entry_points(group=COMMANDS), key=lambda e: e.name):  # tune (spacemanip.gain_design)
        command.load()(sub)
    camp = add_command(sub, "campaign", "robustness campaigns: run, rerun one run, report")
    actions = camp.add_subparsers(dest="action", required=True)
    run = add_command(actions, "run", "run a campaign file (resumes a results folder that holds it)")
    run.add_argument("file", help="a packaged campaign's name (paper_envelope, mass_properties, ...) or a TOML file")
    run.add_argument("--runs", type=int, help="runs (overrides the file's)")
    run.add_argument("--seed", type=int, help="seed (overrides the file's)")
    run.add_argument("--out", help="results folder (default out/campaigns/<file name>)")
    run.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    run.add_argument("--scheduler", help="a Dask scheduler's address, or local:N for a LocalCluster of N workers")
    run.add_argument("--task", type=int, help="runs per task and chunk file of a new folder (default 1024)")
    again = add_command(actions, "rerun", "run one run of a campaign again, with its full time series")
    again.add_argument("results", help="the campaign's results folder")
    again.add_argument("--run", type=int, required=True, help="the run's id")
    again.add_argument("--out", help="folder for its time series, record and plots")
    again.add_argument("--animate", action="store_true", help="with --out: write its 3D replay, replay.html, there")
    again.add_argument("--all", action="store_true", help="print every metric, not only those that matter")
    rep = add_command(actions, "report", "write report.md and its plots into RESULTS/report")
    rep.add_argument("results", help="the campaign's results folder")
    rep.add_argument("--against", help="a baseline campaign's results folder, put side by side with this one")
    anim = add_command(sub, "animate", "write a saved run's 3D replay: one HTML file that opens with no server")
    anim.add_argument("run", help="a run's folder (simulate --out, hil --out, campaign rerun --out)")
    anim.add_argument("--out", help="the HTML file (default RUN/replay.html)")
    anim.add_argument(
        "--video",
        nargs="?",
        const="",
        metavar="FILE",
        help="also a video for slides: FILE.mp4 (needs imageio-ffmpeg) or FILE.gif (default RUN/replay.mp4 or .gif)",
    )
    keys = add_command(sub, "keys", "list every scenario, robot and gain key: unit, default, bound and reason")
    keys.add_argument("section", nargs="?", help="a group (scenario, robot, gains) or a section (surface, link2, ...)")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``spacemanip`` console script.

    Parameters
    ----------
    argv
        The arguments (``sys.argv[1:]`` when None).
    """
    _hold_standard_descriptors()
    out, err = _Guarded(sys.stdout), _Guarded(sys.stderr)
    sys.stdout, sys.stderr = out, err
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # --help, --version (their output is the result) or a usage error
            out.flush()
            code = exc.code if isinstance(exc.code, int) else 2
            return 2 if code == 0 and out.failed else code
        status = _main(args)
        out.flush()
        return 2 if args.command == "keys" and out.failed else status
    finally:
        sys.stdout, sys.stderr = out.stream, err.stream


def _hold_standard_descriptors() -> None:
    """Put ``/dev/null`` on a closed descriptor 0, 1 or 2: else the next file opened would take its number, and
    whatever writes to standard error (a compiler's progress, the C drivers) would write into that file."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)


def _main(args: argparse.Namespace) -> int:
    try:
        return _dispatch(args)
    except KeyboardInterrupt:
        done = (
            "the finished runs are stored; the same command resumes"
            if args.command == "campaign"
            else "nothing written"
        )
        print(f"spacemanip {args.command}: interrupted; {done}", file=sys.stderr)
        return 130
    except RuntimeError as exc:  # the machine: no compiler, a cache that cannot be used, a failed build
        print(f"spacemanip {args.command}: {exc}", file=sys.stderr)
        return 2
    except (ValueError, TypeError, OSError, MemoryError) as exc:
        # The last resort for an input error a command did not catch itself: one line, exit 2.  These are what
        # the project raises for bad input (a message naming the key) and what the OS says of a bad path.
        if os.environ.get("SPACEMANIP_TRACEBACK"):
            raise
        print(f"spacemanip {args.command}: {_one_line(exc)}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        extra = EXTRAS.get((exc.name or "").partition(".")[0])
        if extra is None:
            return _internal_error(args.command, exc)
        print(
            f"spacemanip {args.command}: needs {exc.name}, which is not installed: pip install 'spacemanip[{extra}]'",
            file=sys.stderr,
        )
        return 2
    except Exception as exc:
        return _internal_error(args.command, exc)


def _internal_error(command: str, exc: Exception) -> int:
    """Anything else is a bug of spacemanip's, not the user's input: still one line (no traceback for a user), but
    named as a bug, with exit 3 and the way to see the traceback."""
    if os.environ.get("SPACEMANIP_TRACEBACK"):
        raise exc
    print(
        f"spacemanip {command}: internal error ({type(exc).__name__}: {_one_line(exc)}): a bug of "
        "spacemanip's, not of the input; run again with SPACEMANIP_TRACEBACK=1 for the traceback and report it",
        file=sys.stderr,
    )
    return 3


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 400 else text[:400] + " …"


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "keys":
        return _keys(args)
    if args.command == "animate":
        return _animate(args)
    if args.command == "campaign":
        return _campaign(args)
    if args.command == "simulate":
        return _simulate(args)
    if args.command == "hil":
        return _hil(args)
    handler = getattr(args, "handler", None)  # a command an entry point registered (add_command)
    return handler(args) if handler is not None else 2


if __name__ == "__main__":
    sys.exit(main())
