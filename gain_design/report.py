"""Writing a design: the gains file that ``spacemanip`` reads, the JSON report and the Bode/Nyquist plots."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from spacemanip.config.schema import setting
from spacemanip.gain_design.loops import (
    attitude_loop,
    force_loop,
    loop_frd,
    paper_attitude_plant,
    paper_force_plant,
    valid_band,
)
from spacemanip.gain_design.synthesis import Design, report_dict

__all__ = ["gains_toml", "write_gains", "write_json", "write_plots", "write_whole"]


def write_whole(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file beside it: a kill leaves the old file or the new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _reason(key: str) -> str:
    """A gain's line comment: its unit and the reason for its value, both the schema's (``data/bounds.toml``)."""
    s = setting("gains", key)
    return f"{s.unit}: {s.reason}" if s.unit else s.reason


def gains_toml(d: Design) -> str:
    """The gains as the TOML file :func:`spacemanip.run.control.load_gains` reads, with where they came from."""
    g = d.gains.to_toml_dict()
    s = d.specs
    lines = [
        "# Gains written by `spacemanip tune` (gain_design): force PI and attitude PD chosen on the exact",
        f"# linearization over surface stiffness {s.stiffness[0]:.3g}–{s.stiffness[1]:.3g} N/m "
        f"({s.stiffness_points} points, restitutions {', '.join(f'{e:g}' for e in s.restitutions)}),",
        f"# requirements GM ≥ {s.gm_db} dB, PM ≥ {s.pm_deg}°, delay margin ≥ {s.delay_margin_samples} samples "
        "on both loops.",
        "# The damping and hold gains are inputs of the design, kept as given. Re-run `make tune` to change them.",
        "",
    ]
    for section, table in g.items():
        lines.append(f"[{section}]")
        for key, value in table.items():
            text = ("true" if value else "false") if isinstance(value, bool) else repr(float(value))
            lines.append(f"{key} = {text:<22} # {_reason(f'{section}.{key}')}")
        lines.append("")
    worst_f = min(p.force.gm_db for p in d.points)
    worst_a = min(p.attitude.gm_db for p in d.points)
    lines += [
        "[report]",
        f"passed = {'true' if d.passed else 'false'}",
        f"linear_passed = {'true' if not d.failures else 'false'}",
        f"nonlinear_passed = {'true' if not d.nonlinear_failures else 'false'}",
        f"nonlinear_surfaces_passed = {sum(bool(p.nonlinear and p.nonlinear['passed']) for p in d.points)}",
        f"surfaces = {len(d.points)}",
        f"worst_force_gm_db = {worst_f:.3f}",
        f"worst_force_pm_deg = {min(p.force.pm_deg for p in d.points):.3f}",
        f"worst_attitude_gm_db = {worst_a:.3f}",
        f"worst_attitude_pm_deg = {min(p.attitude.pm_deg for p in d.points):.3f}",
        "",
    ]
    return "\n".join(lines)


def write_gains(d: Design, path: Path) -> None:
    """Write the designed gains as the TOML file :func:`spacemanip.load_gains` reads (with the reasons).

    Parameters
    ----------
    d
        The design.
    path
        The TOML file to write (atomically).
    """
    write_whole(path, gains_toml(d))


def write_json(d: Design, path: Path) -> None:
    """Write the whole report (margins, open loops, checks) as JSON: anyone can recompute the margins from it.

    Parameters
    ----------
    d
        The design.
    path
        The JSON file to write (atomically).
    """

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, (np.floating, np.integer, np.bool_)):
            return clean(x.item())
        return x

    write_whole(path, json.dumps(clean(report_dict(d)), indent=1) + "\n")


def write_plots(d: Design, folder: Path, inertia: float, scenario) -> list[Path]:
    """Bode and Nyquist plots of both loops at every grid point beside the paper's reduced models.

    Drawn by python-control (``bode_plot`` with the margins marked,
    ``nyquist_plot`` with the negative frequencies mirrored and arrows) from
    each loop's response over its valid band (:func:`spacemanip.gain_design.loops.valid_band`).

    Parameters
    ----------
    d
        The design.
    folder
        Where the PNGs go.
    inertia
        K33 about the pitch axis for Eq. (14)'s model.
    scenario
        The case (the loops' valid bands).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import control as ct
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in ("force", "attitude"):
        loops = [(f"k = {p.stiffness:.0e} N/m, e = {p.restitution:g}", getattr(p, f"{name}_loop")) for p in d.points]
        dt = loops[0][1].dt
        paper = (
            force_loop(paper_force_plant(dt), d.gains, d.specs.sensor_delay)
            if name == "force"
            else attitude_loop(paper_attitude_plant(inertia, dt), d.gains, d.specs.sensor_delay)
        )
        band = valid_band(scenario, name)
        named = [*loops, ("paper model", paper)]
        responses = []
        for label, L in named:
            frd = loop_frd(L, band, 800)
            frd.sysname = label
            responses.append(frd)
        plt.figure(figsize=(8, 7))
        ct.bode_plot(responses, display_margins=True, title=f"Bode: {name} loop broken at the plant input")
        fig = plt.gcf()
        fig2 = plt.figure(figsize=(7, 7))
        ct.nyquist_plot(
            [L for _, L in named],
            omega=np.logspace(np.log10(band[0]), np.log10(0.999 * math.pi / dt), 800),
            warn_encirclements=False,
            warn_nyquist=False,
            label=[label for label, _ in named],
            title=f"Nyquist: {name} loop (dashed: negative frequencies)",
        )
        ax2 = fig2.axes[0]
        ax2.set_xlim(-2, 2)
        ax2.set_ylim(-2, 2)
        ax2.set_aspect("equal")
        for f, fname in ((fig, f"bode_{name}.png"), (fig2, f"nyquist_{name}.png")):
            f.savefig(folder / fname, dpi=110)
            plt.close(f)
            written.append(folder / fname)
    return written
