"""The drivers' own struct (``spacemanip/run/native/sm_sim.h``) against its ctypes face,
``spacemanip.run.native.Sim``."""

from __future__ import annotations

import ctypes

import pytest

from spacemanip.model.backend import library
from spacemanip.run.native import Sim, check_struct


def test_the_compiled_struct_is_its_ctypes_face_field_by_field():
    lib = library()
    check_struct(lib)  # the load's own check: raises on any difference
    assert lib.sm_struct_size() == ctypes.sizeof(Sim)
    names, i, offset, size = [], 0, ctypes.c_longlong(), ctypes.c_longlong()
    while (name := lib.sm_sim_field(i, ctypes.byref(offset), ctypes.byref(size))) is not None:
        assert (offset.value, size.value) == (getattr(Sim, name.decode()).offset, getattr(Sim, name.decode()).size)
        names.append(name.decode())
        i += 1
    assert names == [name for name, _ in Sim._fields_]


def _face(fields):
    return type("Face", (ctypes.Structure,), {"_fields_": fields})


def test_a_face_out_of_step_with_the_header_is_refused_naming_the_field():
    fields = list(Sim._fields_)
    at = [name for name, _ in fields].index("rt_t0")
    swapped = [*fields[:at], fields[at + 1], fields[at], *fields[at + 2 :]]  # rt_t0 and rt_wake: same size
    with pytest.raises(RuntimeError, match="differ at 'rt_t0'"):
        check_struct(library(), _face(swapped))
    narrow = [(n, ctypes.c_double * 5) if n == "x" else (n, t) for n, t in fields]  # x of 5, not NX
    with pytest.raises(RuntimeError, match="differ at 'x'"):
        check_struct(library(), _face(narrow))
    with pytest.raises(RuntimeError, match=f"{len(fields)} fields of"):  # the compiled count, against one fewer
        check_struct(library(), _face(fields[:-1]))
