"""Write a traced graph as one C99 function: a `const` temporary per shared node, in order.

Every node reached from the results becomes one temporary, so a subexpression the Python code
computes once (or the hash-consing found twice) is computed once in C too. Constants are
written with Python's repr, the shortest text that parses back to the same double.
"""

from __future__ import annotations

from dataclasses import dataclass

from .c_expr import expression, literal, operand
from .tracer import TRUTH, Graph, Sym

__all__ = ["Argument", "c_function", "c_prototype", "literal", "reachable"]

@dataclass(frozen=True)
class Argument:
    """One argument of a generated function: `size` doubles (a scalar when size is 1)."""

    name: str
    size: int = 1

    def symbols(self, graph: Graph) -> tuple[Sym, ...]:
        if self.size == 1:
            return (graph.var(self.name),)
        return tuple(graph.var(f"{self.name}[{i}]") for i in range(self.size))

    def declaration(self, output: bool) -> str:
        if output:
            return f"double *{self.name}"
        return f"double {self.name}" if self.size == 1 else f"const double *{self.name}"


def reachable(results: list[Sym]) -> list[Sym]:
    """The computed nodes the results depend on, in dependency order."""
    seen: dict[int, Sym] = {}
    stack = list(results)
    while stack:
        s = stack.pop()
        if s.id in seen or s.op in ("const", "var"):
            continue
        seen[s.id] = s
        stack.extend(s.args)
    return [seen[i] for i in sorted(seen)]


def c_function(name: str, doc: str, arguments: list[Argument], results: list[Argument],
               values: list[object], graph: Graph, params_type: str = "QuadParams",
               static: bool = False) -> tuple[str, int]:
    """The C text of `void name(const params_type *p, arguments..., results...)` and its number
    of operations. `values` are the traced results, flattened in the order of `results`.
    """
    syms = [graph.lift(v) for v in values]
    expected = sum(r.size for r in results)
    if len(syms) != expected:
        raise ValueError(f"{name}: {len(syms)} traced results for {expected} result slots")
    signature = ", ".join([f"const {params_type} *p", *(a.declaration(False) for a in arguments),
                           *(r.declaration(True) for r in results)])
    lines = [f"/* {doc} */", f"{'static ' if static else ''}void {name}({signature})", "{", "    (void)p;"]
    nodes = reachable(syms)
    # temporaries numbered in order, so two traces of the same computation read the same
    names = {s.id: f"t{i}" for i, s in enumerate(nodes)}
    for s in nodes:
        ctype = "int" if s.kind == TRUTH else "double"
        lines.append(f"    const {ctype} {names[s.id]} = {expression(s, lambda x: operand(x, names))};")
    k = 0
    for r in results:
        for i in range(r.size):
            s = syms[k]
            text = operand(s, names)
            if s.kind == TRUTH:
                text = f"({text} ? 1.0 : 0.0)"
            lines.append(f"    {r.name}[{i}] = {text};")
            k += 1
    lines.append("}")
    return "\n".join(lines) + "\n", len(nodes)


def c_prototype(name: str, arguments: list[Argument], results: list[Argument],
                params_type: str = "QuadParams") -> str:
    signature = ", ".join([f"const {params_type} *p", *(a.declaration(False) for a in arguments),
                           *(r.declaration(True) for r in results)])
    return f"void {name}({signature});"
