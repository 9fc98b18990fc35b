"""
Design and certify: a robot nobody tuned, over an envelope of surfaces
======================================================================

``spacemanip design`` picks the gains and the passive mechanism together.
Here the robot's main body is a third as heavy as the paper's (109 kg), so
the push recoils it three times faster, and nobody has tuned anything for it.
Its push lasts 3 s: for the paper's 5 s, ``spacemanip design`` answers at once
that the linear joint's stroke allows at most 3.3 s under that recoil.
The envelope spans firm regolith to soft rock (1e3–1e5 N/m), slopes up to 10°
and friction 0.5–0.8.  Every candidate first meets the linear margins on the
stiffness grid (python-control), then flies the design sample through the
campaign engine; CMA-ES moves five keys; the best one is then certified on a
validation sample it never saw (one-sided 95 % Clopper–Pearson lower bound).

The budget is small so that the gallery builds in minutes; the command for a
real design is in the guide (:doc:`/guide/design`).
"""

import os
import tempfile
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib.pyplot as plt

from spacemanip.gain_design.design_report import write_design
from spacemanip.gain_design.requirement import load_requirement
from spacemanip.gain_design.search import design_configuration

SHORT = os.environ.get("SPACEMANIP_EXAMPLES_SHORT") == "1"
budget, design_runs, validation_runs = (6, 6, 12) if SHORT else (18, 24, 300)

ENVELOPE = f"""
[campaign]
seed = 41

[base]
"main_body.mass" = 109.3
push_duration = 3.0

[dispersions]
"surface.stiffness" = {{ dist = "loguniform", low = 1e3, high = 1e5 }}
"surface.restitution" = {{ dist = "uniform", low = 0.2, high = 0.6 }}
"surface.friction" = {{ dist = "uniform", low = 0.5, high = 0.8 }}
"surface.inclination_deg" = {{ dist = "uniform", low = 0.0, high = 10.0 }}

[design]
budget = {budget}
design_runs = {design_runs}
validation_runs = {validation_runs}
seed = 7

[design.space]
"compliance.stiffness" = {{ low = 0.02, high = 0.4 }}
"compliance.damping" = {{ low = 0.3, high = 2.0 }}
"end_effector.sole_compliance" = {{ low = 0.0, high = 1e-3 }}
"push_rise" = {{ low = 0.0, high = 1.5 }}
"force.normal_ki" = {{ low = 4.0, high = 16.0 }}
"""

with tempfile.TemporaryDirectory() as tmp:
    envelope = Path(tmp) / "light_robot.toml"
    envelope.write_text(ENVELOPE, encoding="utf-8")
    specs = {"items": {"stiffness_points": 2 if SHORT else 3}, "restitutions": (0.3,)}
    req = load_requirement(envelope, specs=specs, command="spacemanip design light_robot.toml --out light")
    result = design_configuration(req, Path(tmp) / "light", workers=2, quiet=True)
    report = write_design(result)

    # %%
    # The certificate, and the configuration it holds for.
    c = result.certificate
    print(
        f"{c['passed']} of {c['feasible']} feasible validation draws pass ({100 * c['pass_rate']:.1f} %); "
        f"one-sided 95 % lower bound {100 * c['lower_bound']:.1f} %; every limit at 80 %: "
        f"{100 * c['strict_pass_rate']:.1f} %"
    )
    for key, value in result.best.values.items():
        print(f"  {key:<30} {value:.4g}")
    print((Path(tmp) / "light" / "scenario.toml").read_text(encoding="utf-8").split("\n\n", 1)[1])

    # %%
    # The report's plots: the certificate, the search's best-so-far, the linear margins on the grid.
    names = ["certificate.png", "best_so_far.png", "margins.png"]
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 9))
    for ax, name in zip(axes, names):
        ax.imshow(mpimg.imread(report.parent / name))
        ax.axis("off")
    fig.tight_layout()
    plt.show()
