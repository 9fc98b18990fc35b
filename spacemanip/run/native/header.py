"""The drivers' structs read from their C header, and the two faces made from that one reading.

``sm_sim.h`` is the only place a field of ``sm_model``, ``sm_sim``, ``sm_contact_mode`` or ``sm_pacing``
is written.  :func:`parse` reads its ``typedef struct`` blocks; :func:`ctypes_faces` makes the
``ctypes.Structure`` of each for given vector sizes; :func:`layout_source` writes the C of
``sm_layout_size`` / ``sm_layout_field``, the compiler's own offsets and sizes of every field, which the
build compiles into the library so that the faces are checked against it at load.

The standard library only: the wheel's build (``setup.py``) loads this file by path, without the package.
The parser reads the header's own forms and refuses any other (a field it cannot read is an error naming
it, never a silent gap): one ``typedef struct { ... } name;`` per type, fields of ``long long``,
``double``, ``casadi_int`` or a struct typedef'd before, ``const`` / ``volatile``, one level of pointer,
and arrays sized by a number or a size macro.
"""

from __future__ import annotations

import ctypes
import re
from dataclasses import dataclass

__all__ = ["Field", "ctypes_faces", "layout_source", "parse"]

_SCALARS = {"long long": ctypes.c_longlong, "double": ctypes.c_double, "casadi_int": ctypes.c_longlong}
_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
_BLOCK = re.compile(r"typedef\s+struct\s*\{(?P<body>[^{}]*)\}\s*(?P<name>\w+)\s*;")
_DECL = re.compile(r"^(?P<quals>(?:(?:const|volatile)\s+)*)(?P<type>long\s+long|double|casadi_int|\w+)\s+(?P<rest>.+)$")
_DECLARATOR = re.compile(r"^(?P<ptr>\*?)\s*(?P<name>[A-Za-z_]\w*)(?P<dims>(?:\s*\[\s*\w+\s*\])*)$")


@dataclass(frozen=True)
class Field:
    """One field of a struct as the header declares it.

    ``kind``: ``long long``, ``double``, ``casadi_int`` or a struct's name; ``pointer``: a pointer to it (a
    ``ctypes`` face holds it as an address); ``dims``: its array sizes, numbers or size macros' names;
    ``volatile``: declared so (written from another thread).
    """

    name: str
    kind: str
    pointer: bool
    dims: tuple[int | str, ...]
    volatile: bool


def parse(text: str) -> dict[str, tuple[Field, ...]]:
    """Each ``typedef struct`` of a header's ``text``, by name, its fields in order.

    Parameters
    ----------
    text
        The header.

    Raises
    ------
    ValueError
        A declaration outside the forms read (its text quoted), a struct used before its typedef, or no struct.
    """
    structs: dict[str, tuple[Field, ...]] = {}
    for block in _BLOCK.finditer(_COMMENT.sub(" ", text)):
        fields = []
        for decl in (" ".join(d.split()) for d in block["body"].split(";")):
            if not decl:
                continue
            m = _DECL.match(decl)
            kind = " ".join(m["type"].split()) if m else ""
            if not m or (kind not in _SCALARS and kind not in structs):
                raise ValueError(f"{block['name']}: cannot read the declaration {decl!r}")
            for part in m["rest"].split(","):
                d = _DECLARATOR.match(part.strip())
                if d is None:
                    raise ValueError(f"{block['name']}: cannot read the declarator {part.strip()!r} of {decl!r}")
                dims = tuple(int(n) if n.isdigit() else n for n in re.findall(r"\[\s*(\w+)\s*\]", d["dims"]))
                fields.append(Field(d["name"], kind, bool(d["ptr"]), dims, "volatile" in m["quals"]))
        structs[block["name"]] = tuple(fields)
    if not structs:
        raise ValueError("no typedef struct in the header")
    return structs


def ctypes_faces(structs: dict[str, tuple[Field, ...]], sizes: dict[str, int], suffix: str = "") -> dict[str, type]:
    """The ``ctypes.Structure`` of each of ``structs``, its array sizes from ``sizes``: pointers as addresses.

    A face takes no attribute but its fields (``__slots__``), so a misspelt or moved field is an error, not
    a new attribute that the C never sees.

    Parameters
    ----------
    structs
        :func:`parse`'s reading.
    sizes
        The value of each size macro the arrays name (``NX``, ...).
    suffix
        Added to each class's name (a variant's faces).

    Raises
    ------
    ValueError
        An array sized by a macro missing from ``sizes``.
    """
    faces: dict[str, type] = {}
    for name, fields in structs.items():
        members = []
        for f in fields:
            t = ctypes.c_void_p if f.pointer else _SCALARS.get(f.kind) or faces[f.kind]
            for n in reversed(f.dims):
                if isinstance(n, str) and n not in sizes:
                    raise ValueError(f"{name}.{f.name}: size {n} is not one of {sorted(sizes)}")
                t = t * (sizes[n] if isinstance(n, str) else n)
            members.append((f.name, t))
        faces[name] = type(name + suffix, (ctypes.Structure,), {"__slots__": (), "_fields_": members})
    return faces


def layout_source(structs: dict[str, tuple[Field, ...]], header: str = "sm_sim.h") -> str:
    """The C of ``sm_layout_size`` and ``sm_layout_field`` (declared in ``header``) for ``structs``.

    Parameters
    ----------
    structs
        :func:`parse`'s reading of ``header``.
    header
        The header the C includes.
    """
    out = [
        f"/* Emitted at build from {header} by native/header.py: the compiler's layout of its structs. */",
        "#include <stddef.h>",
        "#include <string.h>",
        "",
        f'#include "{header}"',
        "",
        "typedef struct {",
        "  const char *name;",
        "  size_t offset, size;",
        "} layout_field;",
        "",
    ]
    for name, fields in structs.items():
        out.append(f"static const layout_field {name}_fields[] = {{")
        out += [f'    {{"{f.name}", offsetof({name}, {f.name}), sizeof((({name} *)0)->{f.name})}},' for f in fields]
        out += ["};", ""]
    out += ["static const struct {", "  const char *name;", "  size_t size, n;", "  const layout_field *fields;"]
    out.append("} types[] = {")
    out += [f'    {{"{n}", sizeof({n}), {len(fs)}, {n}_fields}},' for n, fs in structs.items()]
    out += [
        "};",
        "",
        "static long long find(const char *type) {",
        "  long long i;",
        "  for (i = 0; i < (long long)(sizeof types / sizeof types[0]); ++i)",
        "    if (strcmp(types[i].name, type) == 0) return i;",
        "  return -1;",
        "}",
        "",
        "long long sm_layout_size(const char *type) {",
        "  const long long t = find(type);",
        "  return t < 0 ? -1 : (long long)types[t].size;",
        "}",
        "",
        "const char *sm_layout_field(const char *type, long long i, long long *offset, long long *size) {",
        "  const long long t = find(type);",
        "  if (t < 0 || i < 0 || i >= (long long)types[t].n) return NULL;",
        "  *offset = (long long)types[t].fields[i].offset;",
        "  *size = (long long)types[t].fields[i].size;",
        "  return types[t].fields[i].name;",
        "}",
        "",
    ]
    return "\n".join(out)
