"""A C printer for SX functions over lanes: one call evaluates a function at ``LANES`` independent inputs.

CasADi prints an SX function as straight-line scalar C.  The same
instruction list printed over GCC/Clang vector types (``vector_size``)
evaluates ``LANES`` runs at once, one SIMD instruction per operation, which
is how a batch of campaign runs shares one pass of the compiled loop.  Every
operation keeps the scalar code's IEEE result: arithmetic and ``sqrt`` are
exactly rounded lane by lane, comparisons give 0/1, ``if_else`` selects by
bit masks, and the transcendental functions are libm's, called per lane.

Data are lane-interleaved: element ``j`` of an argument for lane ``l`` is
at ``arg[j * LANES + l]``.
"""

from __future__ import annotations

import casadi as ca

LANES = 8  # one AVX-512 register of doubles; two AVX2 ones, which the compiler splits to

_BINARY = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_COMPARE = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==", ca.OP_NE: "!="}
_PER_LANE = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_EXP: "exp", ca.OP_LOG: "log"}
_PER_LANE2 = {ca.OP_ATAN2: "atan2", ca.OP_FMOD: "fmod", ca.OP_POW: "pow"}

PRELUDE = f"""
/* Lanes (derive/lanes.py): {LANES} doubles per vector, masks as 64-bit integers. */
#include <math.h>
#include <string.h>
#ifndef SM_LANES
#define SM_LANES {LANES}
#endif
typedef double sm_v __attribute__((vector_size(8 * SM_LANES)));
typedef long long sm_m __attribute__((vector_size(8 * SM_LANES)));
static inline sm_v sm_bc(double c) {{ sm_v r; int l; for (l = 0; l < SM_LANES; ++l) r[l] = c; return r; }}
static inline sm_v sm_bits(sm_m m) {{ sm_v r; memcpy(&r, &m, sizeof r); return r; }}
static inline sm_m sm_mask(sm_v v) {{ sm_m r; memcpy(&r, &v, sizeof r); return r; }}
/* 0/1 from a comparison's mask, as the scalar code's (a<b). */
static inline sm_v sm_truth(sm_m m) {{ return sm_bits(m & sm_mask(sm_bc(1.0))); }}
static inline sm_v sm_select(sm_m m, sm_v a, sm_v b) {{ return sm_bits((m & sm_mask(a)) | (~m & sm_mask(b))); }}
static inline sm_v sm_load(const double *p) {{ sm_v r; memcpy(&r, p, sizeof r); return r; }}
static inline void sm_store(double *p, sm_v v) {{ memcpy(p, &v, sizeof v); }}
static inline sm_v sm_sqrt(sm_v a) {{ sm_v r; int l; for (l = 0; l < SM_LANES; ++l) r[l] = sqrt(a[l]); return r; }}
/* C99 fmax/fmin: a NaN argument loses to a number. */
static inline sm_v sm_fmax(sm_v a, sm_v b) {{ return sm_select((a > b) | (b != b), a, b); }}
static inline sm_v sm_fmin(sm_v a, sm_v b) {{ return sm_select((a < b) | (b != b), a, b); }}
static inline sm_v sm_fabs(sm_v a) {{ return sm_bits(sm_mask(a) & ~sm_mask(sm_bc(-0.0))); }}
"""


def _per_lane(fn: str, *args: str) -> str:
    inner = ", ".join(f"{a}[l]" for a in args)
    return f"for (l = 0; l < SM_LANES; ++l) t[l] = {fn}({inner});"


def _sine_cosine_pairs(f: ca.Function) -> dict[int, int]:
    """Instruction k (a sine or a cosine) → the later cosine or sine of the same work value, k's partner.

    The value must not be overwritten in between: then one per-lane loop
    computes both and the partner's result waits in a temporary.
    """
    pairs, open_ = {}, {}  # open_: work index → (instruction, op) of an unpaired sin/cos of it
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op in (ca.OP_SIN, ca.OP_COS):
            src = f.instruction_input(k)[0]
            first = open_.get(src)
            if first is not None and first[1] != op:
                pairs[first[0]] = k
                del open_[src]
            elif first is None:
                open_[src] = (k, op)
        if op != ca.OP_OUTPUT:
            for j in f.instruction_output(k):  # a work value overwritten closes what waited on it
                open_.pop(j, None)
    return pairs


def lanes_source(f: ca.Function, name: str | None = None) -> str:
    """C source of ``int <name>(const double **arg, double **res)`` evaluating SX ``f`` over :data:`LANES`.

    Parameters
    ----------
    f
        An SX function with dense inputs and outputs.
    name
        The C function's name (``f``'s when None).
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"lanes_source: {f.name()} is not an SX function (expand it first)")
    name = name or f.name()
    pairs = _sine_cosine_pairs(f)
    body, temps = [], []
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i = f.instruction_input(k)
        o = f.instruction_output(k)
        w = [f"w{j}" for j in i]
        if op == ca.OP_INPUT:
            body.append(f"w{o[0]} = sm_load(arg[{i[0]}] + {i[1]} * SM_LANES);")
        elif op == ca.OP_OUTPUT:
            body.append(f"if (res[{o[0]}]) sm_store(res[{o[0]}] + {o[1]} * SM_LANES, w{i[0]});")
        elif op == ca.OP_CONST:
            body.append(f"w{o[0]} = sm_bc({float(f.instruction_constant(k))!r});")
        elif op in _BINARY:
            body.append(f"w{o[0]} = {w[0]} {_BINARY[op]} {w[1]};")
        elif op in _COMPARE:
            body.append(f"w{o[0]} = sm_truth({w[0]} {_COMPARE[op]} {w[1]});")
        elif op == ca.OP_NEG:
            body.append(f"w{o[0]} = -{w[0]};")
        elif op == ca.OP_SQ:
            body.append(f"w{o[0]} = {w[0]} * {w[0]};")
        elif op == ca.OP_TWICE:
            body.append(f"w{o[0]} = {w[0]} + {w[0]};")
        elif op == ca.OP_ASSIGN:
            body.append(f"w{o[0]} = {w[0]};")
        elif op == ca.OP_SQRT:
            body.append(f"w{o[0]} = sm_sqrt({w[0]});")
        elif op == ca.OP_FABS:
            body.append(f"w{o[0]} = sm_fabs({w[0]});")
        elif op == ca.OP_FMAX:
            body.append(f"w{o[0]} = sm_fmax({w[0]}, {w[1]});")
        elif op == ca.OP_FMIN:
            body.append(f"w{o[0]} = sm_fmin({w[0]}, {w[1]});")
        elif op == ca.OP_IF_ELSE_ZERO:
            body.append(f"w{o[0]} = sm_bits(sm_mask({w[1]}) & ({w[0]} != 0));")
        elif op == ca.OP_NOT:
            body.append(f"w{o[0]} = sm_truth({w[0]} == 0);")
        elif op == ca.OP_AND:
            body.append(f"w{o[0]} = sm_truth(({w[0]} != 0) & ({w[1]} != 0));")
        elif op == ca.OP_OR:
            body.append(f"w{o[0]} = sm_truth(({w[0]} != 0) | ({w[1]} != 0));")
        elif k in pairs:  # the first of a sine and cosine of one value: both in one loop (libm's sincos)
            other = pairs[k]
            sin, cos = (f"w{o[0]}", f"p{other}") if op == ca.OP_SIN else (f"p{other}", f"w{o[0]}")
            temps.append(f"p{other}")
            body.append(
                f"for (l = 0; l < SM_LANES; ++l) {{ t[l] = sin({w[0]}[l]); u[l] = cos({w[0]}[l]); }} "
                + (f"{sin} = t; {cos} = u;")
            )
        elif k in pairs.values():
            body.append(f"w{o[0]} = p{k};")
        elif op in _PER_LANE:
            body.append(f"{_per_lane(_PER_LANE[op], w[0])} w{o[0]} = t;")
        elif op in _PER_LANE2:
            body.append(f"{_per_lane(_PER_LANE2[op], w[0], w[1])} w{o[0]} = t;")
        else:
            raise NotImplementedError(f"lanes_source: operation {op} of {f.name()} has no lane form")
    decl = ", ".join([*(f"w{j}" for j in range(f.sz_w())), *temps])
    lines = "\n  ".join(body)
    return f"""
/* {f.name()} over SM_LANES lanes: {f.n_instructions()} operations, each one vector instruction or a per-lane call. */
int {name}(const double **arg, double **res) {{
  sm_v {decl}, t, u;
  int l;
  (void)l;
  (void)t;
  (void)u;
  {lines}
  return 0;
}}
"""


def lanes_file(functions: list[ca.Function]) -> str:
    """The C file of ``functions`` over lanes (``<name>_lanes`` each), with its prelude."""
    head = "/* Generated by derive/lanes.py (make derive): SX functions over SIMD lanes. Do not edit. */\n"
    return head + PRELUDE + "".join(lanes_source(f) for f in functions)
