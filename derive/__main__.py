"""``python -m derive [--out DIR] [--check]``: regenerate ``generated/``.

``--check`` derives into a scratch folder and exits 1 when ``generated/``
differs from what ``derive/`` produces now (CI's staleness check).
"""

from __future__ import annotations

import argparse
import filecmp
import sys
import tempfile
from pathlib import Path

from derive.codegen import write_generated

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    """Run the derivation; return the process exit code."""
    ap = argparse.ArgumentParser(prog="python -m derive", description=__doc__)
    ap.add_argument("--out", type=Path, default=ROOT / "generated", help="output folder (default: generated/)")
    ap.add_argument("--check", action="store_true", help="compare with --out instead of writing it")
    args = ap.parse_args(argv)
    if not args.check:
        times = write_generated(args.out)
        print(
            f"derive: wrote {args.out} in {times['seconds']:.1f} s "
            f"(sympy {times['seconds_sympy']:.1f} s, CasADi and C {times['seconds'] - times['seconds_sympy']:.1f} s)"
        )
        return 0
    with tempfile.TemporaryDirectory() as scratch:
        fresh = Path(scratch) / "generated"
        times = write_generated(fresh)
        names = sorted(p.name for p in fresh.iterdir())
        old = sorted(p.name for p in args.out.iterdir()) if args.out.is_dir() else []
        _, mismatch, errors = filecmp.cmpfiles(fresh, args.out, names, shallow=False)
        stale = sorted(set(mismatch) | set(errors) | (set(old) ^ set(names)))
    if stale:
        print(f"derive --check: generated/ is stale ({', '.join(stale)}); run 'make derive'", file=sys.stderr)
        return 1
    print(f"derive --check: generated/ is up to date ({times['seconds']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
