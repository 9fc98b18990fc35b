"""The drivers' structs (``spacemanip/run/native/sm_sim.h``) as ``ctypes`` sees them, made from the header; their check.

A run is a constant ``sm_model`` (sizes, period, parameter vectors, limits, sensor) and its data,
``sm_sim`` (counters, state, records, event log), with the rigid contact's mode (``sm_contact_mode``) and
the real-time pacing (``sm_pacing``) in their own structs.  Each face is parsed from the header
(:mod:`spacemanip.run.native.header`), its vector sizes from the generated code's layouts (``MANIFEST.json``),
and :func:`check_struct` compares every face with the compiler's layout when the library loads.
"""

from __future__ import annotations

import ctypes
from functools import cache
from pathlib import Path

from spacemanip.model.layout import CSTATE_LAYOUT, LOOP_VARIANT, NFRIC, Variant, size
from spacemanip.run.native.header import ctypes_faces, parse

__all__ = [
    "HEADER",
    "RECORDS",
    "RECORD_BYTES",
    "RECORD_FLAGS",
    "Model",
    "Sim",
    "check_struct",
    "faces",
    "records",
    "sim_face",
]

HEADER = Path(__file__).with_name("sm_sim.h")


def records(v: Variant) -> tuple[tuple[str, int], ...]:
    """The records a driver of variant ``v`` writes, one row per sample: (``sm_sim`` field, columns)."""
    return (
        ("rec_x", v.nx),  # the state
        ("rec_u", 5),  # the command applied (saturated)
        ("rec_force", 3),  # the contact force, inertial
        ("rec_fric", 3),  # rim points touching, any slipping, most slid
        ("rec_foot", 6),  # the contact point and the sole's normal, inertial
    )


RECORDS = records(LOOP_VARIANT)  # the paper's variant's
RECORD_FLAGS = ("saturated", "phase")  # rec_flags: integers per sample
RECORD_BYTES = 8 * (sum(n for _, n in RECORDS) + len(RECORD_FLAGS))  # a sample's records (the paper's variant)


@cache
def faces(v: Variant) -> dict[str, type[ctypes.Structure]]:
    """Every struct of ``sm_sim.h`` as the drivers of variant ``v`` compile it, by its C name.

    Parameters
    ----------
    v
        The variant: its state's and stops' sizes.
    """
    sizes = {"NX": v.nx, "NFRIC": NFRIC, "NCS": size(CSTATE_LAYOUT), "NSTOPS": len(v.joint_stops)}
    return ctypes_faces(parse(HEADER.read_text(encoding="utf-8")), sizes, "" if v.axes == 1 else f"_axes{v.axes}")


def sim_face(v: Variant) -> type[ctypes.Structure]:
    """The drivers' ``sm_sim`` (a run's data) as the drivers of variant ``v`` compile it.

    Parameters
    ----------
    v
        The variant.
    """
    return faces(v)["sm_sim"]


Sim = sim_face(LOOP_VARIANT)  # the paper's variant's
Model = faces(LOOP_VARIANT)["sm_model"]


def check_struct(lib: ctypes.CDLL, v: Variant = LOOP_VARIANT, face: dict[str, type] | None = None) -> None:
    """Refuse faces that differ from the compiled structs: a struct's size, or a field's name, offset, size.

    Parameters
    ----------
    lib
        The compiled library (its ``sm_layout_size`` and ``sm_layout_field``).
    v
        The variant it is compiled for.
    face
        The faces to check, by C name (default: :func:`faces` of ``v``).

    Raises
    ------
    RuntimeError
        Naming the struct and the first field that differs.
    """
    lib.sm_layout_size.restype = ctypes.c_longlong
    lib.sm_layout_size.argtypes = [ctypes.c_char_p]
    lib.sm_layout_field.restype = ctypes.c_char_p
    lib.sm_layout_field.argtypes = [ctypes.c_char_p, ctypes.c_longlong, ctypes.c_void_p, ctypes.c_void_p]
    offset, width = ctypes.c_longlong(), ctypes.c_longlong()
    for name, structure in (face or faces(v)).items():
        compiled = []
        while f := lib.sm_layout_field(name.encode(), len(compiled), ctypes.byref(offset), ctypes.byref(width)):
            compiled.append((f.decode(), offset.value, width.value))
        ours = [(f, getattr(structure, f).offset, getattr(structure, f).size) for f, _ in structure._fields_]
        where = f"spacemanip/run/native/sm_sim.h's {name} and its ctypes face"
        for c, o in zip(compiled, ours):
            if c != o:
                raise RuntimeError(f"{where} differ at {c[0]!r} (name, offset, bytes) {c} against {o}")
        if len(compiled) != len(ours) or lib.sm_layout_size(name.encode()) != ctypes.sizeof(structure):
            raise RuntimeError(
                f"{where} differ: {len(compiled)} fields of {lib.sm_layout_size(name.encode())} bytes "
                f"against {len(ours)} of {ctypes.sizeof(structure)}"
            )
