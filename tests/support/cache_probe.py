"""A study task that also reports, from the worker that ran it, whether numba compiled the loop there."""

from __future__ import annotations

import dataclasses
import os
import sys
from typing import Any

from balsi.analysis.study import ScenarioTask


@dataclasses.dataclass(frozen=True)
class CacheProbeTask(ScenarioTask):
    """A ScenarioTask whose rows add the worker's pid and how many of the fused modules' CVODE
    callbacks numba loaded from its disk cache (hits) and compiled there (misses)."""

    def __call__(self, spec: Any) -> dict[str, Any]:
        row = super().__call__(spec)
        mods = [m for n, m in sys.modules.items() if n.startswith("balsi_kernel_diagram") and hasattr(m, "cv_rhs")]
        callbacks = [f for m in mods for f in (m.cv_rhs, m.cv_root, m.cv_outputs)]
        row["pid"] = os.getpid()
        row["hits"] = sum(f.cache_hits for f in callbacks)
        row["misses"] = sum(f.cache_hits == 0 for f in callbacks)
        return row
