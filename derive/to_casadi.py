"""Sympy → CasADi SX by a memoized walk of the expression DAG.

Sympy shares identical sub-trees (they hash and compare equal); a walk that
converts each distinct node once keeps that sharing in the SX graph, where a
naive ``lambdify`` onto SX would re-expand it (measured on the 9×9 mass
matrix: ~270,000 instructions against ~1,100).
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import sympy as sp

_UNARY = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.Abs: ca.fabs,
    sp.sqrt: ca.sqrt,
    sp.tanh: ca.tanh,
}


class SympyToSX:
    """Convert sympy expressions to SX, reusing every node already converted.

    Parameters
    ----------
    leaves
        The sympy symbols that become SX inputs, mapped to their SX scalars.
    """

    def __init__(self, leaves: Mapping[sp.Symbol, ca.SX]):
        self._memo: dict[sp.Basic, ca.SX] = dict(leaves)

    def __call__(self, expr: sp.Basic | sp.MatrixBase) -> ca.SX:
        if isinstance(expr, sp.MatrixBase):
            out = ca.SX(*expr.shape)
            for i in range(expr.rows):
                for j in range(expr.cols):
                    out[i, j] = self._convert(expr[i, j])
            return out
        return self._convert(sp.sympify(expr))

    def _convert(self, root: sp.Basic) -> ca.SX:
        # Iterative post-order walk: the model's trees are deeper than Python's recursion limit.
        memo = self._memo
        stack = [root]
        while stack:
            node = stack[-1]
            if node in memo:
                stack.pop()
                continue
            pending = [a for a in node.args if a not in memo]
            if pending:
                stack.extend(pending)
                continue
            stack.pop()
            memo[node] = self._node(node, [memo[a] for a in node.args])
        return memo[root]

    @staticmethod
    def _node(node: sp.Basic, args: list[ca.SX]) -> ca.SX:
        if node.is_Number:
            return ca.SX(float(node))
        if node.is_Symbol:
            raise KeyError(f"symbol {node} is not an input of the function being generated")
        if node.is_Add:
            acc = args[0]
            for a in args[1:]:
                acc = acc + a
            return acc
        if node.is_Mul:
            acc = args[0]
            for a in args[1:]:
                acc = acc * a
            return acc
        if node.is_Pow:
            base, expo = args
            e = node.args[1]
            if e == 2:
                return base * base
            if e == -1:
                return 1 / base
            if e == sp.Rational(1, 2):
                return ca.sqrt(base)
            if e.is_Integer:
                return ca.constpow(base, expo)
            return ca.power(base, expo)
        fn = _UNARY.get(node.func)
        if fn is not None:
            return fn(args[0])
        raise NotImplementedError(f"no CasADi counterpart for sympy {node.func}")


def named_function(name: str, ins: list[tuple[str, ca.SX]], outs: list[tuple[str, ca.SX]]) -> ca.Function:
    """An SX function with named inputs and outputs, dense outputs and common subexpressions merged."""
    return ca.Function(
        name,
        [v for _, v in ins],
        [ca.densify(v) for _, v in outs],
        [n for n, _ in ins],
        [n for n, _ in outs],
        {"cse": True},
    )


def unpack(layout, v: ca.SX) -> dict[str, ca.SX]:
    """Named slices of ``v`` by ``layout`` ((name, size) pairs, in order)."""
    out, i = {}, 0
    for name, n in layout:
        out[name] = v[i] if n == 1 else v[i : i + n]
        i += n
    return out
