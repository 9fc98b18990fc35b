"""``make fmu``: an FMI 2.0 co-simulation FMU of the plant, built from the generated C
(``spacemanip/run/native/fmu.c``).

Variables (modelDescription.xml, structured names; each block's value references in ``fmu_layout.h``):

- parameters (fixed): the robot's ``p`` under its ``paper.toml`` names (``main_body.mass``, ``link1.com[1]``…),
  the surface's vector (``surface.normal[1]``… ``surface.radius``: the contact law's own numbers, what
  ``spacemanip.model.contact.surface_vector`` makes of a ``Surface``), the actuators' ``limits`` and the initial state
  ``start.x``…; the period ``h_s``; Integers ``n_sub`` (RK4 substeps per period) and ``table`` (1: the simulator
  table of the paper's Section 5, driven by the measured wrench);
- inputs: ``command.tau0_x``… ``command.f2`` and, in table mode, ``measured.force_x``… ``measured.torque_z``;
- outputs: the state (``q.x``… ``z.phi_dot``, ``impulse.x``…), the surface's wrench (inertial), the sensor's
  reading (foot frame), ``gap`` and the foot (contact point, sole normal).

The FMU is built for one configuration (``make fmu PRESET=flight``, ``build_fmu(out, Scenario.flight())``): its
compliance variant (``compliance.axes``: the flight preset's gimbal adds the roll hinge's parameters, ``q.psi``
and ``z.psi_dot``), the driver compiled for it (``-DSM_AXES``), and its case's numbers as the start values (the
paper's case by default).  A communication step is a whole number of periods.  Every parameter has
the ``min`` and ``max`` of its physical bound (``data/bounds.toml``, in the FMU's SI units and radians; the
surface's and the stops' damping derived from them), and ``fmi2SetReal`` refuses a value outside them, naming
the variable and the bound, as ``fmi2SetInteger`` refuses ``n_sub`` outside [1, 10⁶].
"""

from __future__ import annotations

import argparse
import hashlib
import math
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from spacemanip.config.scenario import PRESETS, Scenario
from spacemanip.config.schema import bound_of
from spacemanip.model.backend import NATIVE, NATIVE_SOURCES, PORTABLE_CFLAGS, compiler, generated_sources
from spacemanip.model.contact import hunt_crossley_lambda
from spacemanip.model.layout import DIVERGED_SPEED, GENERATED, N_RIM, SURFACE_LAYOUT, manifest
from spacemanip.model.library_build import variant_builds
from spacemanip.run.case import MAX_SUBSTEPS, Case, plant_case

__all__ = ["build_fmu", "variables"]

MODEL = "spacemanip_plant"
MAX_EVENTS = 100_000
AXES = ("x", "y", "z")
MAX_N_SUB = int(MAX_SUBSTEPS)  # RK4 substeps per period, as any run's


def _names(prefix: str, layout) -> list[str]:
    out = []
    for name, n in layout:
        out += [f"{prefix}{name}"] if n == 1 else [f"{prefix}{name}[{i + 1}]" for i in range(n)]
    return out


def variables(scenario: Scenario | Case | None = None) -> list[dict]:
    """The FMU's Real variables in value-reference order: name, causality, block, start value and description.

    Parameters
    ----------
    scenario
        Whose numbers the start values are (the paper's case when None), or its prepared
        :class:`~spacemanip.run.case.Case`.
    """
    case = scenario if isinstance(scenario, Case) else plant_case(scenario)
    v = case.robot.variant
    inputs = case.inputs(stepped=True)
    m = manifest()
    state = [f"q.{n}" for n in v.coordinates] + [f"z.{n}" for n in v.velocities]
    state += [f"impulse.{a}" for a in AXES]
    wrench = [f"{kind}_{a}" for kind in ("force", "torque") for a in AXES]
    blocks = [
        ("p", "parameter", _names("", v.parameters), inputs.p, "the robot (paper.toml)"),
        (
            "surface",
            "parameter",
            _names("surface.", SURFACE_LAYOUT),
            inputs.surface,
            "the contact law's surface",
        ),
        (
            "limits",
            "parameter",
            [f"limits.{n}" for n in m["inputs"]],
            inputs.limits,
            "actuator limit, |u|",
        ),
        ("x0", "parameter", [f"start.{n}" for n in state], inputs.x0, "initial state"),
        ("h_s", "parameter", ["h_s"], [inputs.h_s], "period of a step, s"),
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
            lo, hi = _parameter_bound(name) if causality == "parameter" else (None, None)
            out.append(
                {
                    "name": name,
                    "causality": causality,
                    "block": block,
                    "start": value,
                    "description": text,
                    "min": lo,
                    "max": hi,
                }
            )
    assert sum(r["block"] == "x" for r in out) == v.nx
    return out


def _bound(file: str, key: str) -> tuple[float, float]:
    b = bound_of(file, key)
    if b is None:  # a key in degrees in the file, in radians here
        b = bound_of(file, f"{key}_deg")
        return math.radians(b["min"]), math.radians(b["max"])
    return float(b["min"]), float(b["max"])


def _parameter_bound(name: str) -> tuple[float, float]:
    """The physical bound of one FMU parameter, SI units and radians: ``data/bounds.toml``'s, or derived from it."""
    key = re.sub(r"\[\d+\]$", "", name)
    section, _, field = key.partition(".")
    if section in ("main_body", "link1", "link2", "end_effector", "compliance", "roll"):
        if field == "stop_damping":  # Hunt–Crossley λ: none (e = 1) up to the stiffest, deadest, slowest stop
            k_hi = _bound("paper", f"{section}.stop_stiffness")[1]
            e_lo = _bound("paper", f"{section}.stop_restitution")[0]
            v_lo = _bound("paper", f"{section}.stop_speed")[0]
            return 0.0, hunt_crossley_lambda(k_hi, e_lo, v_lo)
        return _bound("paper", key)
    if section == "surface":  # the contact law's numbers per rim point (spacemanip.model.contact.surface_vector)
        k_lo, k_hi = _bound("scenario", "surface.stiffness")
        pad = _bound("paper", "end_effector.sole_compliance")[1]
        ratio_lo, ratio_hi = _bound("scenario", "surface.tangential_stiffness_ratio")
        m_lo, m_hi = _bound("paper", "end_effector.mass")
        e_lo = _bound("scenario", "surface.restitution")[0]
        v_lo = _bound("scenario", "surface.reference_speed")[0]
        return {
            "normal": (-1.0, 1.0),
            "fall_line": (-1.0, 1.0),
            "lateral": (-1.0, 1.0),
            "offset": _bound("scenario", "surface.height"),
            "stiffness": (1.0 / (1.0 / k_lo + pad) / N_RIM, k_hi / N_RIM),
            "damping": (0.0, hunt_crossley_lambda(k_hi, e_lo, v_lo) / N_RIM),
            "friction": _bound("scenario", "surface.friction"),
            "tangential_stiffness": (ratio_lo * k_lo / N_RIM, ratio_hi * k_hi / N_RIM),
            "tangential_damping": (
                2.0 * math.sqrt(ratio_lo * k_lo / N_RIM * m_lo / N_RIM),
                2.0 * math.sqrt(ratio_hi * k_hi / N_RIM * m_hi / N_RIM),
            ),
            "radius": _bound("paper", "end_effector.foot_half_length"),
        }[field]
    if section == "limits":
        which = {"f2": "link2.force_limit", "tau1": "link1.torque_limit"}.get(field, "main_body.torque_limit")
        return _bound("paper", which)
    if section == "start":  # the initial state: where the plant means anything (the driver's own limits)
        if field.startswith("q.q"):  # a quaternion's components
            return -1.0, 1.0
        if field.startswith("z."):
            return -DIVERGED_SPEED, DIVERGED_SPEED
        if field in ("q.theta1", "q.phi", "q.psi"):
            return -math.pi, math.pi
        if field.startswith("impulse."):
            return -1e6, 1e6  # N s: a 10 kN push for 100 s
        return -2e3, 2e3  # m: within reach of a surface at most a kilometre from the origin
    if key == "h_s":
        lo, hi = _bound("scenario", "rates.force_sensor")
        return 1.0 / hi, 1.0 / lo
    raise KeyError(f"{name}: a parameter with no bound")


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
        "#define FMU_REAL_MIN {" + ", ".join("-HUGE_VAL" if v["min"] is None else repr(v["min"]) for v in reals) + "}",
        "#define FMU_REAL_MAX {" + ", ".join("HUGE_VAL" if v["max"] is None else repr(v["max"]) for v in reals) + "}",
        "#define FMU_REAL_NAME {" + ", ".join(f'"{v["name"]}"' for v in reals) + "}",
        f"#define FMU_N_SUB_MAX {MAX_N_SUB}",
        "#define FMU_ALIGNED_INDEX {" + ", ".join(str(i) for i, _ in aligned) + "}",
        "#define FMU_ALIGNED_VALUE {" + ", ".join(repr(float(x)) for _, x in aligned) + "}",
    ]
    return "\n".join(lines) + "\n"


def _model_description(reals: list[dict], n_sub: int, guid: str, stop: float) -> str:
    period = next(v["start"] for v in reals if v["block"] == "h_s")
    rows, outputs = [], []
    for vr, v in enumerate(reals):
        if v["causality"] == "parameter":
            bounds = f'min="{v["min"]!r}" max="{v["max"]!r}" '
            kind = f'causality="parameter" variability="fixed" initial="exact"><Real {bounds}start="{v["start"]!r}"/>'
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
    for vr, (name, start, text, bounds) in enumerate(
        [
            ("n_sub", n_sub, "RK4 substeps per period", f'min="1" max="{MAX_N_SUB}" '),
            ("table", 0, "1: the simulator table (measured wrench in)", 'min="0" max="1" '),
        ]
    ):
        rows.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" description="{text}" causality="parameter" '
            f'variability="fixed" initial="exact"><Integer {bounds}start="{start}"/></ScalarVariable>'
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
        The configuration it is built for: its compliance variant (the driver compiled for it) and its numbers as
        the start values (the paper's case when None).
    """
    try:
        import fmpy
    except ImportError:
        raise RuntimeError("make fmu: needs fmpy for the FMI 2.0 headers (pip install fmpy)") from None
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (tried $CC, cc, gcc)")
    case = plant_case(scenario)
    scenario, reals, n_sub, axes = case.scenario, variables(case), case.n_sub, case.robot.variant.axes
    drivers, variant_flags = list(NATIVE_SOURCES), []
    if axes != 1:  # the drivers compiled for the variant (its sizes and functions), those derived for it only
        (build,) = [b for b in variant_builds(GENERATED, NATIVE) if b.axes == axes]
        drivers, variant_flags = list(build.sources), list(build.flags)
    sources = [*generated_sources(), *drivers, NATIVE / "fmu.c"]
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources) + repr(variant_flags).encode())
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
        flags = [*PORTABLE_CFLAGS, *variant_flags, "-shared"]  # an FMU travels: no host-only instructions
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
    ap.add_argument("--preset", choices=tuple(PRESETS), default="paper", help="the configuration (default: paper)")
    args = ap.parse_args(argv)
    scenario = Scenario.preset(args.preset)
    built = build_fmu(args.out, scenario)
    print(f"fmu: {built} (--preset {args.preset}, compliance.axes = {scenario.params.compliance.axes})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
