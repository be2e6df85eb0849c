"""quad_native.fmu: the physics core's formulas traced into C, with hand-written FMI plumbing
(docs/native.md).

tracer.py   records what a core function computes on symbolic values (one expression graph)
c_expr.py   the C text of one node of such a graph
emit_c.py   writes a graph as a C function, every shared subexpression computed once
model.py    which core functions become which C functions, and the tables the hand-written C
            reads: variables, structs, the core's rules, codes, limits and messages
build.py    writes the sources, compiles them, and packs quad_native.fmu (FMI 2.0) or
            quad_native_fmi3.fmu (FMI 3.0)
platforms.py  the platforms an FMU carries; cross-compiling with zig cc; universal Mach-O
c/          the hand-written C: the stepping loop (vehicle.c) and the co-simulation rules
            (cosim.c) that every FMI glue calls, the FMI 2.0 API (fmi2_quad.c), the FMI 3.0 layer
            over it (fmi3_quad.c), CPython's random generator and pymap3d's geodetic conversion
"""
