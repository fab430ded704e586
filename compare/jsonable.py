"""One converter from results to plain Python values for JSON: :func:`plain`.

Used for every JSON file, EXR header and page lightgap writes.  It imports
only numpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["plain"]


def plain(value: Any, *, finite: bool = False) -> Any:
    """``value`` as plain Python values: dicts with str keys, lists, str, int, float, bool and None.

    Parameters
    ----------
    value : Any
        Mappings (keys turned to str), lists and tuples (to lists), numpy arrays
        (to nested lists) and scalars (to Python scalars), objects with a
        ``to_dict()`` (converted through it), other objects (to ``str``).
    finite : bool
        False: floats stay as they are, NaN and ±inf included (Python's
        ``json`` writes them as ``NaN``/``Infinity``).  True: non-finite
        floats become None, the form strict JSON (``allow_nan=False``) and the
        report read.

    Returns
    -------
    Any
        A new structure; ``value`` is not modified.
    """
    if isinstance(value, Mapping):
        return {str(k): plain(v, finite=finite) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v, finite=finite) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist(), finite=finite)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and finite and not math.isfinite(value):
        return None
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if hasattr(value, "to_dict"):
        return plain(value.to_dict(), finite=finite)
    return str(value)
