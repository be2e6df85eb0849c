"""Run the core's formula functions on symbolic values and record what they compute.

A `Sym` stands for a double (or a C truth value) and every arithmetic operation on it adds a
node to its `Graph`. Nodes are hash-consed: the same operation on the same operands is the
same node, so subexpressions shared anywhere in a traced call (within one rhs, across the
stages of an RK4 step) are computed once in the emitted C.

Nothing is simplified: each node is exactly one IEEE operation the Python code performs, in
the order Python performs it, so the C computes bit-identical doubles (C99 without contraction
into fused multiply-adds). Only operations on two constants are folded, in Python, which rounds
them the way C would.

`tracing()` points the core's elementwise namespace (`backend.SCALAR`, the default `xm` of every
formula, through which the core also calls exp and expm1 on parameters) at functions that accept
both floats and Syms, so functions that never take an `xm` argument (Vehicle.outputs, say) trace
too. Python control flow on a Sym (`if x > 0:`) cannot be
traced and raises TracingError naming the problem: formulas must use `xm.where`.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterator
from contextlib import contextmanager

from ..core import backend
from .c_expr import inline

REAL, TRUTH = "real", "truth"


class TracingError(TypeError):
    """A traced function did something that has no C equivalent (branching on a symbolic value)."""


class SelectorBranch(Exception):
    """Python control flow on a value that depends on selectors only (fixed Integer parameters
    with a known set of values, such as the frame layout): the caller traces once per value.

    Or, with `condition` (its C text), on a truth value computed from parameters only (`if
    p.motor_tau_up <= 0.0`, "is drag on?"): the caller traces once per truth value, and the C
    dispatcher evaluates the condition at run time."""

    def __init__(self, names: tuple[str, ...], condition: str | None = None) -> None:
        super().__init__(f"branch on {condition or ', '.join(names)}")
        self.names = names
        self.condition = condition


class Graph:
    """All nodes of one traced function, in creation (hence dependency) order."""

    def __init__(self, selectors: dict[str, str] | None = None) -> None:
        self.nodes: list[Sym] = []
        self._index: dict[tuple, Sym] = {}
        self.selectors = selectors or {}  # C name of an input -> the selector it is
        self.conditions: dict[str, bool] = {}  # C text of a parameter-only condition -> its value here

    def node(self, op: str, args: tuple, kind: str = REAL, value: object = None) -> Sym:
        key = (op, value if op != "const" else repr(value), *(a.id for a in args))
        found = self._index.get(key)
        if found is not None:
            return found
        sym = Sym(self, len(self.nodes), op, args, kind, value)
        self.nodes.append(sym)
        self._index[key] = sym
        return sym

    def const(self, value: float) -> Sym:
        return self.node("const", (), value=float(value))

    def var(self, c_name: str, kind: str = REAL) -> Sym:
        """An input of the traced function, spelled `c_name` in C."""
        return self.node("var", (), kind, c_name)

    def lift(self, x: object) -> Sym:
        if isinstance(x, Sym):
            if x.graph is not self:
                raise TracingError("a symbolic value from another trace")
            return x
        if isinstance(x, bool):
            return self.node("const", (), TRUTH, x)
        if isinstance(x, (int, float)):
            return self.const(x)
        raise TracingError(f"cannot trace a value of type {type(x).__name__}: {x!r}")


_FOLD = {
    "add": operator.add, "sub": operator.sub, "mul": operator.mul, "div": operator.truediv,
    "lt": operator.lt, "le": operator.le, "gt": operator.gt, "ge": operator.ge, "eq": operator.eq,
    "ne": operator.ne,
}
_COMPARISONS = ("lt", "le", "gt", "ge", "eq", "ne")


class Sym:
    """One node: an operation on earlier nodes, a constant, or an input."""

    __slots__ = ("graph", "id", "op", "args", "kind", "value")

    def __init__(self, graph: Graph, id_: int, op: str, args: tuple, kind: str, value: object) -> None:
        self.graph, self.id, self.op, self.args, self.kind, self.value = graph, id_, op, args, kind, value

    def __repr__(self) -> str:
        return f"Sym#{self.id}({self.op})"

    __hash__ = object.__hash__

    def _binary(self, op: str, a: object, b: object) -> Sym:
        g = self.graph
        a, b = g.lift(a), g.lift(b)
        if a.op == "const" and b.op == "const" and a.kind == REAL and b.kind == REAL:
            try:
                return g.lift(_FOLD[op](a.value, b.value))
            except ZeroDivisionError:
                pass  # C gives inf or nan here; leave it to C
        return g.node(op, (a, b), TRUTH if op in _COMPARISONS else REAL)

    def __add__(self, o): return self._binary("add", self, o)
    def __radd__(self, o): return self._binary("add", o, self)
    def __sub__(self, o): return self._binary("sub", self, o)
    def __rsub__(self, o): return self._binary("sub", o, self)
    def __mul__(self, o): return self._binary("mul", self, o)
    def __rmul__(self, o): return self._binary("mul", o, self)
    def __truediv__(self, o): return self._binary("div", self, o)
    def __rtruediv__(self, o): return self._binary("div", o, self)
    def __pow__(self, o): return call("pow", self, o)
    def __rpow__(self, o): return call("pow", o, self)
    def __neg__(self): return self.graph.node("neg", (self,))
    def __pos__(self): return self
    def __abs__(self): return call("fabs", self)
    def __lt__(self, o): return self._binary("lt", self, o)
    def __le__(self, o): return self._binary("le", self, o)
    def __gt__(self, o): return self._binary("gt", self, o)
    def __ge__(self, o): return self._binary("ge", self, o)
    def __eq__(self, o): return self._binary("eq", self, o)  # type: ignore[override]
    def __ne__(self, o): return self._binary("ne", self, o)  # type: ignore[override]

    def _logic(self, op: str, a: object, b: object) -> Sym:
        g = self.graph
        return g.node(op, (g.lift(a), g.lift(b)), TRUTH)

    def __or__(self, o): return self._logic("or", self, o)
    def __ror__(self, o): return self._logic("or", o, self)
    def __and__(self, o): return self._logic("and", self, o)
    def __rand__(self, o): return self._logic("and", o, self)

    def inputs(self) -> set[str]:
        """C names of the inputs this value depends on."""
        found, stack, seen = set(), [self], set()
        while stack:
            s = stack.pop()
            if s.id in seen:
                continue
            seen.add(s.id)
            if s.op == "var":
                found.add(str(s.value))
            stack.extend(s.args)
        return found

    def any(self) -> Sym:
        """numpy's reduction, of one value (the core's "any vehicle of the batch?" tests)."""
        return self

    def __bool__(self) -> bool:
        inputs = self.inputs()
        if self.op == "const":
            return bool(self.value)
        if inputs and inputs <= set(self.graph.selectors):
            raise SelectorBranch(tuple(sorted(self.graph.selectors[i] for i in inputs)))
        if inputs and self.kind == TRUTH and all(i.startswith("p->") for i in inputs):
            text = inline(self)
            if text in self.graph.conditions:
                return self.graph.conditions[text]
            raise SelectorBranch((), text)
        raise TracingError("Python control flow on a traced value (an `if`, `and`, `or` or `not` on it); "
                           "write the formula with xm.where so it runs on arrays and in C alike")

    def __float__(self) -> float:
        raise TracingError("a traced value passed to a function that needs a float (math.*?); use the xm namespace")

    __index__ = __int__ = __float__


def _graph_of(*xs: object) -> Graph | None:
    return next((x.graph for x in xs if isinstance(x, Sym)), None)


def call(fn: str, *args: object) -> Sym:
    """A libm call on traced arguments (folded when all of them are constants)."""
    g = _graph_of(*args)
    lifted = tuple(g.lift(a) for a in args)
    if all(a.op == "const" for a in lifted):
        return g.const(getattr(math, fn)(*(a.value for a in lifted)))
    return g.node("call", lifted, value=fn)


def _traced(fn: str, scalar):
    def apply(*args):
        return call(fn, *args) if _graph_of(*args) is not None else scalar(*args)
    apply.__name__ = fn
    return apply


def where(cond, a, b):
    g = _graph_of(cond, a, b)
    if g is None:
        return a if cond else b
    a, b = g.lift(a), g.lift(b)
    return g.node("where", (g.lift(cond), a, b), a.kind)


def clip(x, lo, hi):
    """`lo if x < lo else hi if x > hi else x`, as backend.SCALAR's clip."""
    if _graph_of(x, lo, hi) is None:
        return lo if x < lo else hi if x > hi else x
    return where(x < lo, lo, where(x > hi, hi, x))


def maximum(*args):
    """Python's max: keeps the first of equals, and an item replaces the running maximum only
    when it compares greater (so NaN behaves as in Python)."""
    items = list(args[0]) if len(args) == 1 else list(args)
    if _graph_of(*items) is None:
        return max(items)
    best = items[0]
    for item in items[1:]:
        best = where(item > best, item, best)
    return best


def minimum(*args):
    """Python's min, likewise."""
    items = list(args[0]) if len(args) == 1 else list(args)
    if _graph_of(*items) is None:
        return min(items)
    best = items[0]
    for item in items[1:]:
        best = where(item < best, item, best)
    return best


TRACING_FUNCTIONS = {
    "sin": _traced("sin", math.sin), "cos": _traced("cos", math.cos), "sqrt": _traced("sqrt", math.sqrt),
    "atan2": _traced("atan2", math.atan2), "asin": _traced("asin", math.asin), "exp": _traced("exp", math.exp),
    "expm1": _traced("expm1", math.expm1),
    "where": where, "clip": clip, "maximum": maximum, "minimum": minimum,
}


@contextmanager
def tracing() -> Iterator[None]:
    """While active, backend.SCALAR's functions accept Syms (floats still work as before)."""
    saved = {name: getattr(backend.SCALAR, name) for name in TRACING_FUNCTIONS}
    missing = set(vars(backend.SCALAR)) - set(saved) - {"pi"}
    if missing:
        raise TracingError(f"backend.SCALAR has functions the tracer does not know: {sorted(missing)}")
    try:
        for name, fn in TRACING_FUNCTIONS.items():
            setattr(backend.SCALAR, name, fn)
        yield
    finally:
        for name, fn in saved.items():
            setattr(backend.SCALAR, name, fn)
