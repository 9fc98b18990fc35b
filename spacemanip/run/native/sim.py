"""The drivers' own struct, ``sm_sim`` (``spacemanip/run/native/sm_sim.h``), as ``ctypes`` sees it, and its check.

The struct is the run time's, written by hand (not generated): what a run
was set up with, where it stands, its records and event log, the rigid
model's contact mode, the interrupt flag and the real-time pacing.  Only
its vector sizes come from the generated code's layouts (``MANIFEST.json``).
"""

from __future__ import annotations

import ctypes
from functools import cache

from spacemanip.model.layout import CSTATE_LAYOUT, LOOP_VARIANT, NFRIC, Variant, size

__all__ = ["RECORDS", "RECORD_BYTES", "RECORD_FLAGS", "Sim", "check_struct", "records", "sim_face"]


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

_NCS = size(CSTATE_LAYOUT)
_LL, _D, _P = ctypes.c_longlong, ctypes.c_double, ctypes.c_void_p  # pointers as addresses


@cache
def sim_face(v: Variant) -> type[ctypes.Structure]:
    """The drivers' ``sm_sim`` as the drivers of variant ``v`` compile it (its state and stops' sizes)."""
    nx, nstops = v.nx, len(v.joint_stops)

    class Sim(ctypes.Structure):
        """The drivers' ``sm_sim`` (``spacemanip/run/native/sm_sim.h``), field by field: pointers as addresses.

        The vector sizes are the generated code's (``MANIFEST.json``, the variant's); the rest is
        the struct's own.  :func:`check_struct` compares it with the compiled
        struct when the library loads.
        """

        _fields_ = _fields(nx, nstops)

    Sim.__qualname__ = Sim.__name__ = "Sim" if v.axes == 1 else f"Sim_axes{v.axes}"
    return Sim


def _fields(nx: int, nstops: int) -> list:
    return [
        *((name, _LL) for name in ("n_samples", "per_ctrl", "n_sub", "external", "max_events", "aligned")),
        ("h_s", _D),
        *((name, _P) for name in ("p", "surface", "control")),
        ("limits", _D * 5),
        *((name, _LL) for name in ("k", "resume", "saturated", "phase", "n_events", "pending")),
        ("interrupt", _LL),  # volatile in C: set from another thread (Ctrl-C)
        ("x", _D * nx),
        ("fric", _D * NFRIC),
        ("cstate", _D * _NCS),
        ("u", _D * 5),
        ("raw", _D * 5),
        ("x_start", _D * nx),
        ("gap_start", _D),
        *((name, _D * 6) for name in ("reading", "wrench", "sensor_sum", "average", "foot")),
        ("sensor_std", _D * 6),
        ("sensor_bias", _D * 6),
        ("noise_seed", _LL),
        ("stop_depth", _D * nstops),
        ("stop_peak", _D * nstops),
        *((name, _D) for name in ("gap", "peak", "fail_t", "fail_value")),
        ("depth_peak", _D),  # the deepest rim point at a recorded sample (compliant drivers; 0 for the rigid one)
        *((name, _P) for name, _ in records(LOOP_VARIANT)),
        ("rec_flags", _P),
        ("event_t", _P),
        *((name, _P) for name in ("event_kind", "event_detail")),
        ("event_value", _P),
        ("rigid", _P),
        *((name, _LL) for name in ("contact_mode", "contact_point", "contact_other", "sliding")),
        ("held", _LL * nstops),
        ("anchor", _D * 3),
        ("anchor_rotation", _D * 9),
        ("slide_direction", _D * 3),
        ("slid_total", _D),
        ("time_steps", _LL),
        ("resting", _LL),
        ("realtime", _LL),
        ("rt_t0", _D),
        ("rt_wake", _D),
        *((name, _P) for name in ("rec_late", "rec_compute")),
        ("iw", _P),
        ("w", _P),
    ]


Sim = sim_face(LOOP_VARIANT)  # the paper's variant's


def check_struct(lib: ctypes.CDLL, face: type[ctypes.Structure] = Sim) -> None:
    """Refuse a ``ctypes`` face that differs from the compiled ``sm_sim``: its size, or a field's name, offset, size.

    Parameters
    ----------
    lib
        The compiled library (its ``sm_struct_size`` and ``sm_sim_field``).
    face
        The ``ctypes.Structure`` that mirrors it.

    Raises
    ------
    RuntimeError
        Naming the first field that differs.
    """
    lib.sm_sim_field.restype = ctypes.c_char_p
    lib.sm_sim_field.argtypes = [ctypes.c_longlong, ctypes.POINTER(_LL), ctypes.POINTER(_LL)]
    compiled, offset, width = [], _LL(), _LL()
    while (name := lib.sm_sim_field(len(compiled), ctypes.byref(offset), ctypes.byref(width))) is not None:
        compiled.append((name.decode(), offset.value, width.value))
    ours = [(name, getattr(face, name).offset, getattr(face, name).size) for name, _ in face._fields_]
    where = "spacemanip/run/native/sm_sim.h and its ctypes face spacemanip.run.native.Sim"
    for c, o in zip(compiled, ours):
        if c != o:
            raise RuntimeError(f"{where} differ at {c[0]!r} (name, offset, bytes) {c} against {o}")
    if len(compiled) != len(ours) or lib.sm_struct_size() != ctypes.sizeof(face):
        raise RuntimeError(
            f"{where} differ: {len(compiled)} fields of {lib.sm_struct_size()} bytes "
            f"against {len(ours)} of {ctypes.sizeof(face)}"
        )
