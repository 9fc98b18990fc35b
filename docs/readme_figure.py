"""Draw the README's picture, ``docs/readme_figure.png``: the paper's case, Fig. 3 (the push normal to the surface).

    .venv/bin/python docs/readme_figure.py [OUT.png]

The picture is this script's output, committed beside it (as ``generated/`` is ``make derive``'s); rerun it
when the case or the plot changes.  ``tests/test_readme.py`` runs it into a temporary folder.
"""

from __future__ import annotations

import sys
from pathlib import Path


def draw(out: Path) -> Path:
    """Run the paper's case and write its Fig. 3 to ``out``; refuse to draw a case whose verdict fails."""
    import matplotlib

    matplotlib.use("Agg")
    from spacemanip import simulate

    result = simulate()
    if not result.verdict.passed:  # the README says the paper's case passes
        raise SystemExit(f"the paper's case fails its verdict: {result.verdict.failed}")
    force, _ = result.plot()
    force.savefig(out, dpi=90)
    return out


if __name__ == "__main__":
    print(draw(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("readme_figure.png")))
