"""Writing a design: the gains file that ``spacemanip`` reads, the JSON report and the Bode/Nyquist plots."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from gain_design.loops import attitude_loop, force_loop, frequencies, paper_attitude_plant, paper_force_plant
from gain_design.synthesis import Design, report_dict


def _atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file, so a failure leaves nothing half-written."""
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


REASONS = {
    "normal_kp": "N/N, < 1: best worst-case margin over the grid and the rigid limit (Eq. 11, P = z⁻¹)",
    "normal_ki": "N/(N s): Ki = bandwidth (1 + Kp), the slow pole of Eq. (11)'s loop",
    "tangential_kp": "N/N: the tangential force is only held near zero (kept as given)",
    "tangential_ki": "N/(N s) (kept as given)",
    "normal_damping": "N s/m on the contact point's velocity: the loop needs damping, Ki < b (1+Kp)/m (kept as given)",
    "tangential_damping": "N s/m along the surface (kept as given)",
    "linear_kp": "N/m: soft joint hold before touchdown (kept as given)",
    "linear_kd": "N s/m (kept as given)",
    "rotary_kp": "N m/rad (kept as given)",
    "rotary_kd": "N m s/rad (kept as given)",
    "kp": "N m/rad: K33 ωn² on Eq. (14), K33 about the pitch axis while pushing",
    "kd": "N m s/rad: 2 ζ ωn K33",
    "push_feedforward": "Eq. (13)'s push torque cancelled from the measured force (else the offset τ/Kp stays)",
    "rotary_margin_deg": "deg: the push ends when θ1 would come this close to an end after the release's run "
    "(kept as given)",
    "linear_margin": "m: likewise for the linear joint; covers the retract hold's transient (kept as given)",
}


def gains_toml(d: Design) -> str:
    """The gains as the TOML file :func:`spacemanip.control.load_gains` reads, with where they came from."""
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
            lines.append(f"{key} = {text:<22} # {REASONS[key]}")
        lines.append("")
    worst_f = min(p.force.gm_db for p in d.points)
    worst_a = min(p.attitude.gm_db for p in d.points)
    lines += [
        "[report]",
        f"passed = {'true' if d.passed else 'false'}",
        f"worst_force_gm_db = {worst_f:.3f}",
        f"worst_force_pm_deg = {min(p.force.pm_deg for p in d.points):.3f}",
        f"worst_attitude_gm_db = {worst_a:.3f}",
        f"worst_attitude_pm_deg = {min(p.attitude.pm_deg for p in d.points):.3f}",
        "",
    ]
    return "\n".join(lines)


def write_gains(d: Design, path: Path) -> None:
    _atomic_write(path, gains_toml(d))


def write_json(d: Design, path: Path) -> None:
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

    _atomic_write(path, json.dumps(clean(report_dict(d)), indent=1) + "\n")


def _response(L, w):
    A, B, C, D = L.A, L.B, L.C, L.D
    n = A.shape[0]
    return np.array([complex((C @ np.linalg.solve(np.exp(1j * x * L.dt) * np.eye(n) - A, B) + D)[0, 0]) for x in w])


def write_plots(d: Design, folder: Path, inertia: float, w_min: float) -> list[Path]:
    """Bode and Nyquist plots of both loops at every grid point, beside the paper's reduced models."""
    import matplotlib

    matplotlib.use("Agg", force=False)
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
        # The analysis band: below it the push is over (see gain_design.synthesis).
        w = frequencies(dt, (1.0 if name == "force" else 0.5) * w_min, 800)
        fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        fig2, ax2 = plt.subplots(figsize=(6, 6))
        for label, L in [*loops, ("paper model", paper)]:
            r = _response(L, w)
            style = {"color": "k", "ls": "--", "lw": 1.5} if label == "paper model" else {"lw": 1.0}
            ax[0].semilogx(w, 20 * np.log10(np.abs(r)), label=label, **style)
            phase = np.degrees(np.unwrap(np.angle(r)))
            phase -= 360.0 * np.round((phase[len(w) // 4] + 90.0) / 360.0)  # one branch for every curve
            ax[1].semilogx(w, phase, **style)
            ax2.plot(r.real, r.imag, label=label, **style)
        ax[0].axhline(0, color="grey", lw=0.5)
        ax[1].axhline(-180, color="grey", lw=0.5)
        ax[0].set_ylabel("|L| [dB]")
        ax[1].set_ylabel("phase [deg]")
        ax[1].set_xlabel("frequency [rad/s]")
        ax[0].set_title(f"Bode: {name} loop broken at the plant input (exact linearization vs paper)")
        ax[0].legend(fontsize=7)
        for a in ax:
            a.grid(alpha=0.3, which="both")
        fig.tight_layout()
        ax2.plot([-1], [0], "r+", ms=12)
        ax2.set_xlim(-2, 2)
        ax2.set_ylim(-2, 2)
        ax2.set_aspect("equal")
        ax2.grid(alpha=0.3)
        ax2.set_title(f"Nyquist: {name} loop")
        ax2.legend(fontsize=7)
        fig2.tight_layout()
        for f, fname in ((fig, f"bode_{name}.png"), (fig2, f"nyquist_{name}.png")):
            f.savefig(folder / fname, dpi=110)
            plt.close(f)
            written.append(folder / fname)
    return written
