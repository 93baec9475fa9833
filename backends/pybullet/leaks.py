"""A workaround for a reference leak in PyBullet's mesh shapes.

``createVisualShape`` / ``createCollisionShape`` with ``GEOM_MESH`` arrays take new references to
the ``vertices``, ``normals`` and ``uvs`` lists and to each of their per-vertex rows that they
never release (2 each in pybullet 3.2.x; ``indices`` and the ``*ShapeArray`` calls are not
affected). Every built
house therefore kept its mesh rows and their floats alive, ~0.15 MB per house, which the soak
(``benchmarks/soak.py``: workers rebuilding houses in their scene cache over thousands of
episodes) saw as steady RSS growth. :func:`without_row_leak` gives back exactly the references
the call took, measured per row against the count before it, so a PyBullet without the leak is
left alone.
"""

from __future__ import annotations

import ctypes
import sys
from collections.abc import Callable
from typing import Any

_ROW_ARGUMENTS = ("vertices", "normals", "uvs")
_decref = ctypes.pythonapi.Py_DecRef
_decref.argtypes = [ctypes.py_object]
_decref.restype = None


def without_row_leak(create: Callable[..., int], *args: Any, **kwargs: Any) -> int:
    """``create(*args, **kwargs)`` (a PyBullet ``create*Shape``), then drop the references it
    kept to the rows of the ``vertices`` / ``normals`` / ``uvs`` lists."""
    lists = [kwargs[key] for key in _ROW_ARGUMENTS if kwargs.get(key) is not None]
    held = lists + [row for rows in lists for row in rows]
    # Counted the same way before and after (by its owner, by ``held`` and as the argument; no
    # loop variable or zip tuple that would hold one more at one of the two moments).
    before = [sys.getrefcount(held[i]) for i in range(len(held))]
    shape = create(*args, **kwargs)
    for i in range(len(held)):
        for _ in range(sys.getrefcount(held[i]) - before[i]):  # > 0 only for references PyBullet kept
            _decref(held[i])
    return shape
