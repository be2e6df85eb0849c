"""The FMI side of quadfmu: variable tables, the pythonfmu slave adapters and the builder.

Nothing here is imported by the physics core. `slave.py` and `variables.py` travel inside the
FMU (see build.py); keep them free of imports outside the standard library, numpy, pythonfmu
and their own package.
"""
