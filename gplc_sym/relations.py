"""Relations (comparisons) inside a control law, found and latched symbolically.

A GPLC law switches: rows turn on at g = c, branches flip at dp_k = 0, buffers stop overlapping.
A variable-step solver integrating such a law must see a smooth right-hand side between
switches and stop exactly at each one. The standard remedy (Modelica's semantics) is to latch
relations: they are evaluated only at initialization and at events, held in between, and their
switching functions a - b are the event indicators. This module finds every comparison node in
the symbolic expressions, so a user's own conditions are covered without being declared, and
rebuilds the expressions with those nodes replaced by latched values.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca

COMPARISONS = (ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE)


def _is_relation(e: ca.SX) -> bool:
    return any(e.is_op(op) for op in COMPARISONS)


def find_relations(exprs: Sequence[ca.SX]) -> list[ca.SX]:
    """Every comparison node that depends on something, once, in a deterministic order."""
    found: list[ca.SX] = []
    seen: set[int] = set()

    def walk(e: ca.SX) -> None:
        key = e.element_hash()
        if key in seen or e.is_leaf():
            return
        seen.add(key)
        for k in range(e.n_dep()):
            walk(e.dep(k))
        if _is_relation(e) and not e.is_constant():
            found.append(e)

    for expr in exprs:
        for element in ca.vertsplit(ca.vec(expr)) if expr.numel() else []:
            walk(element)
    return found


def switching_function(relation: ca.SX) -> ca.SX:
    """a - b for the relation a < b (or <=, ==, !=): it crosses zero where the relation flips."""
    return relation.dep(0) - relation.dep(1)


def replace_relations(exprs: Sequence[ca.SX], relations: Sequence[ca.SX], values: ca.SX) -> list[ca.SX]:
    """`exprs` with relation k replaced by values[k], shared subexpressions kept shared."""
    target = {r.element_hash(): values[k] for k, r in enumerate(relations)}
    memo: dict[int, ca.SX] = {}

    def rebuild(e: ca.SX) -> ca.SX:
        key = e.element_hash()
        if key in memo:
            return memo[key]
        if key in target:
            out = target[key]
        elif e.is_leaf():
            out = e
        else:
            deps = [rebuild(e.dep(k)) for k in range(e.n_dep())]
            out = ca.SX.unary(e.op(), deps[0]) if len(deps) == 1 else ca.SX.binary(e.op(), deps[0], deps[1])
        memo[key] = out
        return out

    result = []
    for expr in exprs:
        if expr.numel() == 0:
            result.append(expr)
            continue
        elements = [rebuild(x) for x in ca.vertsplit(ca.vec(expr))]
        result.append(ca.reshape(ca.vertcat(*elements), expr.shape[0], expr.shape[1]))
    return result
