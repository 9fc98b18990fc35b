"""The drivers' structs (``spacemanip/run/native/sm_sim.h``): faces made from the header, against the compiled one."""

from __future__ import annotations

import ctypes

import pytest

from spacemanip.model.backend import library
from spacemanip.model.layout import LOOP_VARIANT
from spacemanip.run.native import Model, Sim, check_struct
from spacemanip.run.native.header import ctypes_faces, parse
from spacemanip.run.native.sim import HEADER, faces

STRUCTS = ("sm_model", "sm_contact_mode", "sm_pacing", "sm_sim")


def test_every_struct_of_the_header_is_its_compiled_layout_field_by_field():
    lib = library()
    check_struct(lib)  # the load's own check: raises on any difference
    assert tuple(faces(LOOP_VARIANT)) == STRUCTS
    for name, face in faces(LOOP_VARIANT).items():
        assert lib.sm_layout_size(name.encode()) == ctypes.sizeof(face)
        names, i, offset, size = [], 0, ctypes.c_longlong(), ctypes.c_longlong()
        while (field := lib.sm_layout_field(name.encode(), i, ctypes.byref(offset), ctypes.byref(size))) is not None:
            member = getattr(face, field.decode())
            assert (offset.value, size.value) == (member.offset, member.size)
            names.append(field.decode())
            i += 1
        assert names == [n for n, _ in face._fields_]
    assert lib.sm_layout_size(b"sm_nothing") == -1


def test_the_model_is_apart_from_the_data_and_the_mode_and_pacing_have_their_own_structs():
    sim = {n for n, _ in Sim._fields_}
    assert {"n_samples", "h_s", "limits", "p"} <= {n for n, _ in Model._fields_}
    assert not sim & {n for n, _ in Model._fields_}, "a model field also in the data"
    assert {"model", "contact", "pacing", "x", "k", "rec_x", "event_t"} <= sim
    s = Sim()
    with pytest.raises(AttributeError):
        s.h_s = 1e-3  # the period is the model's: a face takes no stray attribute


def _faces_with(fields_of_sim):
    structs = dict(parse(HEADER.read_text(encoding="utf-8")))
    structs["sm_sim"] = fields_of_sim(structs["sm_sim"])
    return ctypes_faces(structs, {"NX": LOOP_VARIANT.nx, "NFRIC": 40, "NCS": 12, "NSTOPS": 3})


def test_a_face_out_of_step_with_the_compiled_struct_is_refused_naming_the_field():
    at = [f.name for f in parse(HEADER.read_text(encoding="utf-8"))["sm_sim"]].index("gap")
    swapped = _faces_with(lambda f: (*f[:at], f[at + 1], f[at], *f[at + 2 :]))  # gap and peak: same size
    with pytest.raises(RuntimeError, match="sm_sim and its ctypes face differ at 'gap'"):
        check_struct(library(), face=swapped)
    with pytest.raises(RuntimeError, match="sm_sim and its ctypes face differ: 41 fields of"):
        check_struct(library(), face=_faces_with(lambda f: f[:-1]))


HEADER_FORMS = """
typedef struct { long long a, b[3]; double c[N]; } inner;
typedef struct {
  const inner *model; /* a pointer */
  volatile long long flag;
  inner part;
  double *rows, grid[2][N];
} outer;
"""


def test_the_parser_reads_the_headers_forms_and_sizes_arrays_by_their_macros():
    structs = parse(HEADER_FORMS)
    outer = ctypes_faces(structs, {"N": 4})["outer"]
    assert [n for n, _ in outer._fields_] == ["model", "flag", "part", "rows", "grid"]
    assert ctypes.sizeof(outer) == 8 + 8 + (8 + 24 + 32) + 8 + 64
    assert structs["outer"][1].volatile and structs["outer"][0].pointer
    with pytest.raises(ValueError, match="size N is not one of"):
        ctypes_faces(structs, {})


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("typedef struct { float a; } s;", "cannot read the declaration 'float a'"),
        ("typedef struct { other a; } s;", "cannot read the declaration 'other a'"),
        ("typedef struct { double a[n + 1]; } s;", "cannot read the declarator"),
        ("struct s { double a; };", "no typedef struct"),
    ],
)
def test_a_declaration_the_parser_cannot_read_is_an_error_quoting_it(text, message):
    with pytest.raises(ValueError, match=message):
        parse(text)
