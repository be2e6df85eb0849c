"""Elementwise math for one vehicle (Python floats) or many (numpy arrays).

Every formula in the core is written once against one of these namespaces, so the same body
runs fast on floats inside the FMU and vectorised on arrays for batches of vehicles.
"""

from __future__ import annotations

import math
from functools import cache
from types import SimpleNamespace


def _where_scalar(cond, a, b):
    return a if cond else b


def _clip_scalar(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


SCALAR = SimpleNamespace(
    sin=math.sin, cos=math.cos, sqrt=math.sqrt, atan2=math.atan2, asin=math.asin, exp=math.exp, expm1=math.expm1,
    where=_where_scalar, clip=_clip_scalar, maximum=max, minimum=min, pi=math.pi,
)

@cache
def _array_namespace() -> SimpleNamespace:
    # numpy is imported only here, on first use: one vehicle (the FMU) needs no numpy at all.
    import numpy as np

    return SimpleNamespace(
        sin=np.sin, cos=np.cos, sqrt=np.sqrt, atan2=np.arctan2, asin=np.arcsin, exp=np.exp, expm1=np.expm1,
        where=np.where, clip=np.clip, maximum=np.maximum, minimum=np.minimum, pi=np.pi,
    )


def __getattr__(name: str):
    if name == "ARRAY":
        return _array_namespace()
    raise AttributeError(name)
