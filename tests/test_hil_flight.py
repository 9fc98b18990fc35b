"""The flight configuration on the simulator table (the paper's Section 5): its gimbal over UDP, in C, as an FMU.

The flight preset (``Scenario.flight()``, ``--preset flight``) flies the two-axis compliance: its state has 24
entries, not 22.  Served over UDP, built into the plant library with its case file, built into an FMU, or paced in
real time, it gives what ``simulate(Scenario.flight())`` gives; a peer or a program of the other variant is refused
in one line.
"""

from __future__ import annotations

import socket
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

from spacemanip import Scenario, simulate
from spacemanip.cli import main
from spacemanip.hil import udp
from spacemanip.hil.latency import served_run
from spacemanip.model.layout import variant
from spacemanip.model.library_build import compiler
from spacemanip.outcome.results import Result

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def offline():
    """``simulate(Scenario.flight())``: the run every other path is held to."""
    return simulate(Scenario.flight())


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _same_run(served: Result, offline: Result) -> None:
    """1e-9 N and 1e-9 m, and the same verdict (the Python controller's numpy against the generated C: ulps)."""
    assert served.variant.nx == offline.variant.nx == 24
    assert np.abs(served.force - offline.force).max() <= 1e-9
    for name in ("base_position", "ee_position"):
        assert np.abs(getattr(served, name) - getattr(offline, name)).max() <= 1e-9, name
    assert [(e.name, e.passed) for e in served.verdict] == [(e.name, e.passed) for e in offline.verdict]


def test_the_flight_plant_served_over_udp_from_the_command_line_is_the_offline_run(offline, tmp_path, capsys):
    """``spacemanip hil --preset flight --plant-only`` and ``hil --preset flight --connect`` over the loopback."""
    port, codes = _free_port(), {}
    out = tmp_path / "served"
    served_args = ["hil", "--preset", "flight", "--plant-only", "--port", str(port), "--wait", "120", "--out", str(out)]
    served_args += ["--sample-timeout-ms", "5000"]  # lockstep on a loaded machine: no command is held, none late
    plant = threading.Thread(target=lambda: codes.setdefault("plant", main(served_args)))
    plant.start()
    codes["controller"] = main(["hil", "--preset", "flight", "--connect", str(port), "--wait", "120", "--quiet"])
    plant.join(300)
    assert codes == {"controller": 0, "plant": 0 if offline.verdict.passed else 1}
    served = Result.load(out)
    _same_run(served, offline)
    assert served.wire["protocol"] == udp.VERSION == 3 and served.wire["refused"] == 0 and served.wire["held"] == 0
    assert served.gains == offline.gains and served.gains.source == "flight_gains.toml"


def test_a_peer_of_the_other_variant_is_refused_in_one_line():
    """A paper controller (22 states) at a flight plant (24): the controller stops naming both, the plant counts
    the HELLO, answers it and waits on for its own controller."""
    box: dict = {}
    ready = threading.Event()

    def told(port):
        box["port"] = port
        ready.set()

    def serve():
        try:
            udp.serve_plant(0, Scenario.flight(), duration=0.1, connect_timeout=3.0, ready=lambda p: told(p))
        except TimeoutError as exc:
            box["plant"] = str(exc)
        ready.set()

    thread = threading.Thread(target=serve)
    thread.start()
    ready.wait(30)
    with pytest.raises(ValueError) as refused:
        udp.run_controller(box["port"], Scenario.paper(), timeout=5.0)
    thread.join(30)
    text = str(refused.value)
    assert "\n" not in text and "the plant serves compliance.axes = 2 (24 states" in text
    assert "this controller compliance.axes = 1 (22 states" in text
    assert "packets of another variant: the plant is compliance.axes = 2" in box["plant"]
    with pytest.raises(udp.OtherVariant, match=r"compliance\.axes = 1 \(22 states, 5 commands\), not"):
        udp.unpack(udp.pack(udp.HELLO, 0, 0.0, (), 7), variant(2))


def test_the_flight_plant_in_lockstep_with_latency_zero_is_the_offline_run(offline):
    """The same through the API (served_run), the scenario's own gains on both ends."""
    run = served_run(0.0, Scenario.flight(), sample_timeout=1.0)
    assert run.held == 0 and run.refused == 0 and run.watchdog_t is None
    _same_run(run.result, offline)


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_the_flight_case_from_c_alone_is_simulates(offline, tmp_path):
    """``make example PRESET=flight``'s steps: the plant library built for the gimbal, its case file, the example
    program compiled against the library's own sm_plant.h; its force and positions are simulate()'s to 1e-9.  The
    program refuses the paper's case (another variant) in one line."""
    from spacemanip.hil.build import build_plant, write_case

    static, _ = build_plant(tmp_path / "plant", axes=2)
    assert "#define SM_AXES 2" in (tmp_path / "plant" / "sm_plant.h").read_text()
    write_case(tmp_path / "flight.txt", Scenario.flight())
    exe = tmp_path / "flight_case"
    main_c = ROOT / "examples" / "paper_case" / "main.c"
    subprocess.run(
        [compiler(), "-O2", f"-I{tmp_path / 'plant'}", str(main_c), str(static), "-lm", "-o", str(exe)], check=True
    )
    subprocess.run([str(exe), str(tmp_path / "flight.txt"), str(tmp_path / "out.csv")], check=True)
    d = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    r = offline
    push = d[:, 1:4] @ r.scenario.surface.frame.T * np.array([-1.0, -1.0, 1.0])
    assert np.array_equal(d[:, 0], r.t)
    assert np.abs(np.stack([push[:, 2], push[:, 0]], axis=1) - r.force).max() < 1e-9
    assert np.abs(d[:, 4:7] - r.base_position).max() < 1e-9
    assert np.abs(d[:, 7:10] - r.ee_position).max() < 1e-9
    write_case(tmp_path / "paper.txt")
    args = [str(exe), str(tmp_path / "paper.txt"), str(tmp_path / "no.csv")]
    ran = subprocess.run(args, capture_output=True, text=True)
    assert ran.returncode == 2 and ran.stderr.count("\n") == 1
    assert "compliance.axes = 1, this program is built for 2" in ran.stderr


class _Zero:
    """A controller that commands nothing, at the sensor's rate."""

    rate = 1000.0

    def reset(self, robot, scenario, q0):
        pass

    def update(self, t, measurement):
        from spacemanip.run.control import Command

        return Command(u=np.zeros(5))


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_the_fmu_built_for_the_flight_configuration_validates_and_equals_simulate_with_zero_inputs(tmp_path):
    """``make fmu PRESET=flight``'s build: fmpy finds nothing wrong; its variables are the gimbal's (q.psi, the
    roll's parameters); stepped with zero inputs it gives simulate() with a zero controller (1e-9 asked: the FMU
    is built without the host's FMA instructions, the rest is the same C)."""
    pytest.importorskip("fmpy")
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.validation import validate_fmu

    from spacemanip.hil.fmu import build_fmu

    s = Scenario.flight()
    path = build_fmu(tmp_path, s)
    assert validate_fmu(str(path)) == []
    md = read_model_description(path)
    names = [v.name for v in md.modelVariables]
    assert {"q.psi", "z.psi_dot", "roll.stiffness", "start.q.psi"} <= set(names)
    vr = {v.name: v.valueReference for v in md.modelVariables if v.type == "Real"}
    state = [vr[n] for n in names if n.startswith(("q.", "z.", "impulse."))]
    assert len(state) == 24
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    duration, h = 2.0, 1e-3
    xs = [np.array(fmu.getReal(state))]
    for k in range(round(duration / h)):
        fmu.doStep(k * h, h)
        xs.append(np.array(fmu.getReal(state)))
    fmu.terminate()
    fmu.freeInstance()
    xs = np.array(xs)
    r = simulate(s, controller=_Zero(), duration=duration)
    v = r.variant
    for got, want in ((xs[:, v.q_block], r.q), (xs[:, v.z_block], r.z)):
        assert np.abs(got - want).max() <= 1e-9 * max(1.0, np.abs(want).max())


def test_the_flight_configuration_in_real_time_reports_its_timing(tmp_path, capsys):
    """``spacemanip hil --preset flight``: paced by the clock, its timing printed and saved, its trajectory the
    offline run's bit for bit."""
    out = tmp_path / "rt"
    assert main(["hil", "--preset", "flight", "--duration", "0.3", "--quiet", "--out", str(out)]) in (0, 1)
    text = capsys.readouterr().out
    assert "the offline run, bit for bit" in text and "real time: 301 samples at 1000 Hz" in text
    timing = np.loadtxt(out / "timing.csv", delimiter=",", skiprows=1)
    assert timing.shape == (301, 3)
    assert Result.load(out).variant.nx == 24
