"""JSON output of analysis results: strict JSON (NaN and ±inf become null)."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

__all__ = ["jsonable", "dumps"]


def jsonable(obj: Any) -> Any:
    """A copy of ``obj`` with numpy scalars/arrays as lists and non-finite floats as None.

    Examples
    --------
    >>> jsonable({"a": np.array([1.0, np.nan]), "b": (np.int64(2), float("inf"))})
    {'a': [1.0, None], 'b': [2, None]}
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def dumps(obj: Any) -> str:
    """Strict, indented JSON text of ``obj`` (see :func:`jsonable`), with a final newline.

    Examples
    --------
    >>> dumps({"x": float("nan")})
    '{\\n  "x": null\\n}\\n'
    """
    return json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n"
