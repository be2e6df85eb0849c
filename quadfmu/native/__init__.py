"""quad_native.fmu: the physics core's formulas traced into C, with hand-written FMI plumbing.

tracer.py   records what a core function computes on symbolic values (one expression graph)
emit_c.py   writes such a graph as a C function, every shared subexpression computed once
model.py    which core functions become which C functions, and the tables (variables,
            parameters, limits) the hand-written C reads
build.py    writes the sources, compiles them, and packs quad_native.fmu (FMI 2.0) or
            quad_native_fmi3.fmu (FMI 3.0)
platforms.py  the platforms an FMU carries; cross-compiling with zig cc; universal Mach-O
c/          the hand-written C: FMI 2.0 API, FMI 3.0 layer over it, instance state, the stepping loop
"""
