"""The C text of one node of a traced graph: its constants, operators and calls.

Used by the tracer (the C text of a parameter-only condition names a variant) and by emit_c
(every node of a function); it knows nodes by their fields only (op, args, value).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol


class Node(Protocol):
    """What of a traced node (tracer.Sym) its C text needs."""

    id: int
    op: str
    args: tuple
    value: object


_INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/", "lt": "<", "le": "<=", "gt": ">", "ge": ">=",
          "eq": "==", "ne": "!=", "or": "|", "and": "&"}


def literal(value: object) -> str:
    """A number as C reads it back exactly (Python's repr)."""
    if isinstance(value, bool):
        return "1" if value else "0"
    v = float(value)
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    text = repr(v)
    return f"({text})" if text.startswith("-") else text


def operand(sym: Node, names: dict[int, str] | None = None) -> str:
    if sym.op == "const":
        return literal(sym.value)
    if sym.op == "var":
        return str(sym.value)
    return names[sym.id] if names else f"t{sym.id}"


def expression(sym: Node, write: Callable[[Node], str]) -> str:
    """The C of one node, its arguments written by `write`."""
    a = [write(x) for x in sym.args]
    if sym.op in _INFIX:
        return f"{a[0]} {_INFIX[sym.op]} {a[1]}"
    if sym.op == "neg":
        return f"-{a[0]}"
    if sym.op == "call":
        return f"{sym.value}({', '.join(a)})"
    if sym.op == "where":
        return f"{a[0]} ? {a[1]} : {a[2]}"
    raise ValueError(f"no C for node {sym.op}")


def inline(sym: Node) -> str:
    """One C expression for a value (no temporaries): the text a dispatcher tests."""
    if sym.op in ("const", "var"):
        return operand(sym)
    return f"({expression(sym, inline)})"
