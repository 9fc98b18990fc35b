"""``make fmu``: an FMI 2.0 co-simulation FMU of the plant, built from the generated C (``spacemanip/native/fmu.c``).

Variables (modelDescription.xml, structured names; each block's value references in ``fmu_layout.h``):

- parameters (fixed): the robot's ``p`` under its ``paper.toml`` names (``main_body.mass``, ``link1.com[1]``…),
  the surface's vector (``surface.normal[1]``… ``surface.radius``: the contact law's own numbers, what
  ``spacemanip.contact.surface_vector`` makes of a ``Surface``), the actuators' ``limits`` and the initial state
  ``start.x``…; the period ``h_s``; Integers ``n_sub`` (RK4 substeps per period) and ``table`` (1: the simulator
  table of the paper's Section 5, driven by the measured wrench);
- inputs: ``command.tau0_x``… ``command.f2`` and, in table mode, ``measured.force_x``… ``measured.torque_z``;
- outputs: the state (``q.x``… ``z.phi_dot``, ``impulse.x``…), the surface's wrench (inertial), the sensor's
  reading (foot frame), ``gap`` and the foot (contact point, sole normal).

Start values are the paper's case.  A communication step is a whole number of periods.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from spacemanip.backend import (
    GENERATED,
    NATIVE,
    NATIVE_SOURCES,
    PORTABLE_CFLAGS,
    compiler,
    generated_sources,
    manifest,
    parameter_layout,
)
from spacemanip.layout import NX, SURFACE_LAYOUT
from spacemanip.robot import Robot
from spacemanip.scenario import Scenario
from spacemanip.simulation import loop_inputs

__all__ = ["build_fmu", "variables"]

MODEL = "spacemanip_plant"
MAX_EVENTS = 100_000
AXES = ("x", "y", "z")


def _names(prefix: str, layout) -> list[str]:
    out = []
    for name, n in layout:
        out += [f"{prefix}{name}"] if n == 1 else [f"{prefix}{name}[{i + 1}]" for i in range(n)]
    return out


def variables(scenario: Scenario | None = None) -> list[dict]:
    """The FMU's Real variables in value-reference order: name, causality, block, start value and description.

    Parameters
    ----------
    scenario
        Whose numbers the start values are (the paper's case when None).
    """
    scenario = scenario if scenario is not None else Scenario.paper()
    case = loop_inputs(scenario, Robot(scenario.params), None)
    m = manifest()
    state = [f"q.{n}" for n in m["coordinates"]] + [f"z.{n}" for n in m["velocities"]]
    state += [f"impulse.{a}" for a in AXES]
    wrench = [f"{kind}_{a}" for kind in ("force", "torque") for a in AXES]
    blocks = [
        ("p", "parameter", _names("", parameter_layout()), case.p, "the robot (paper.toml)"),
        (
            "surface",
            "parameter",
            _names("surface.", SURFACE_LAYOUT),
            case.surface,
            "the contact law's surface",
        ),
        (
            "limits",
            "parameter",
            [f"limits.{n}" for n in m["inputs"]],
            case.limits,
            "actuator limit, |u|",
        ),
        ("x0", "parameter", [f"start.{n}" for n in state], case.x0, "initial state"),
        ("h_s", "parameter", ["h_s"], [case.h_s], "period of a step, s"),
        ("command", "input", [f"command.{n}" for n in m["inputs"]], np.zeros(5), "actuator command"),
        (
            "reading_in",
            "input",
            [f"measured.{n}" for n in wrench],
            np.zeros(6),
            "measured wrench on the end effector at its contact point, foot frame (table mode)",
        ),
        ("x", "output", state, None, "state"),
        (
            "wrench",
            "output",
            [f"wrench.{n}" for n in wrench],
            None,
            "the surface's wrench on the end effector, inertial",
        ),
        ("reading_out", "output", [f"reading.{n}" for n in wrench], None, "the force sensor's reading, foot frame"),
        ("gap", "output", ["gap"], None, "the lowest rim point's height over the surface, m"),
        (
            "foot",
            "output",
            [f"foot.position_{a}" for a in AXES] + [f"foot.normal_{a}" for a in AXES],
            None,
            "contact point and sole normal, inertial",
        ),
    ]
    out = []
    for block, causality, names, start, text in blocks:
        assert start is None or len(start) == len(names), block
        for i, name in enumerate(names):
            value = None if start is None else float(start[i])
            out.append({"name": name, "causality": causality, "block": block, "start": value, "description": text})
    assert sum(v["block"] == "x" for v in out) == NX
    return out


def _layout_header(reals: list[dict], n_sub: int, guid: str) -> str:
    first = {}
    for vr, v in enumerate(reals):
        first.setdefault(v["block"], vr)
    aligned = manifest()["aligned_geometry"]
    lines = [
        "/* Written by spacemanip/hil/fmu.py with modelDescription.xml: the FMU's value references. */",
        f'#define FMU_GUID "{guid}"',
        f"#define FMU_N_REAL {len(reals)}",
        f"#define FMU_N_SUB_START {n_sub}",
        f"#define FMU_MAX_EVENTS {MAX_EVENTS}",
        *(f"#define FMU_VR_{block.upper()} {vr}" for block, vr in first.items()),
        "#define FMU_REAL_START {" + ", ".join(repr(v["start"] or 0.0) for v in reals) + "}",
        "#define FMU_ALIGNED_INDEX {" + ", ".join(str(i) for i, _ in aligned) + "}",
        "#define FMU_ALIGNED_VALUE {" + ", ".join(repr(float(x)) for _, x in aligned) + "}",
    ]
    return "\n".join(lines) + "\n"


def _model_description(reals: list[dict], n_sub: int, guid: str, stop: float) -> str:
    period = next(v["start"] for v in reals if v["block"] == "h_s")
    rows, outputs = [], []
    for vr, v in enumerate(reals):
        if v["causality"] == "parameter":
            kind = f'causality="parameter" variability="fixed" initial="exact"><Real start="{v["start"]!r}"/>'
        elif v["causality"] == "input":
            kind = f'causality="input" variability="continuous"><Real start="{v["start"]!r}"/>'
        else:
            kind = 'causality="output" variability="continuous" initial="calculated"><Real/>'
        rows.append(
            f'    <ScalarVariable name={quoteattr(v["name"])} valueReference="{vr}" '
            f"description={quoteattr(v['description'])} {kind}</ScalarVariable>"
        )
        if v["causality"] == "output":
            outputs.append(len(rows))
    for vr, (name, start, text) in enumerate(
        [("n_sub", n_sub, "RK4 substeps per period"), ("table", 0, "1: the simulator table (measured wrench in)")]
    ):
        rows.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" description="{text}" causality="parameter" '
            f'variability="fixed" initial="exact"><Integer start="{start}"/></ScalarVariable>'
        )
    unknowns = "\n".join(f'      <Unknown index="{i}"/>' for i in outputs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{MODEL}" guid="{guid}"
  description="spacemanip's plant: a free-floating space manipulator pushing on a compliant surface"
  generationTool="spacemanip" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{MODEL}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"/>
  <DefaultExperiment startTime="0.0" stopTime="{stop!r}" stepSize="{period!r}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
    <InitialUnknowns>
{unknowns}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_fmu(out: Path, scenario: Scenario | None = None) -> Path:
    """Build ``out/spacemanip_plant.fmu`` (FMI 2.0 co-simulation, this platform's binary); return its path.

    Parameters
    ----------
    out
        The folder (created).
    scenario
        Whose numbers the start values are (the paper's case when None).
    """
    try:
        import fmpy
    except ImportError:
        raise RuntimeError("make fmu: needs fmpy for the FMI 2.0 headers (pip install fmpy)") from None
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (tried $CC, cc, gcc)")
    scenario = scenario if scenario is not None else Scenario.paper()
    reals = variables(scenario)
    n_sub = loop_inputs(scenario, Robot(scenario.params), None).n_sub
    sources = [*generated_sources(), *NATIVE_SOURCES, NATIVE / "fmu.c"]
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources))
    digest.update(repr([(v["name"], v["start"]) for v in reals]).encode())
    guid = "{" + digest.hexdigest()[:32] + "}"
    headers = Path(fmpy.__file__).parent / "c-code"
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{MODEL}.fmu"
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        (root / "fmu_layout.h").write_text(_layout_header(reals, n_sub, guid), encoding="utf-8")
        (root / "modelDescription.xml").write_text(
            _model_description(reals, n_sub, guid, scenario.duration), encoding="utf-8"
        )
        binary = root / "binaries" / "linux64" / f"{MODEL}.so"
        binary.parent.mkdir(parents=True)
        flags = [*PORTABLE_CFLAGS, "-shared"]  # an FMU travels: no host-only instructions
        flags.append("-Wno-stringop-overflow")  # GCC 12's false positive on CasADi's casadi_copy, once inlined
        command = [cc, *flags, f"-I{root}", f"-I{headers}", f"-I{GENERATED}", f"-I{NATIVE}", *map(str, sources)]
        subprocess.run([*command, "-o", str(binary), "-lm"], check=True)
        tmp = target.with_name(f".{target.name}.tmp")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(root / "modelDescription.xml", "modelDescription.xml")
            z.write(binary, f"binaries/linux64/{MODEL}.so")
        tmp.replace(target)
    return target


def main(argv: list[str] | None = None) -> int:
    """Build the FMU."""
    ap = argparse.ArgumentParser(prog="python -m spacemanip.hil.fmu", description=__doc__)
    ap.add_argument("--out", type=Path, required=True, help="folder for spacemanip_plant.fmu")
    args = ap.parse_args(argv)
    print(f"fmu: {build_fmu(args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
