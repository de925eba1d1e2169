"""A study task that also reports, from the worker that ran it, whether numba compiled the loop there."""

from __future__ import annotations

import dataclasses
import os
import sys
from typing import Any

from balsi.analysis.study import ScenarioTask


@dataclasses.dataclass(frozen=True)
class CacheProbeTask(ScenarioTask):
    """A ScenarioTask whose rows add the worker's pid and numba's cache hits and misses of ``drive``."""

    def __call__(self, spec: Any) -> dict[str, Any]:
        row = super().__call__(spec)
        mods = [m for n, m in sys.modules.items() if n.startswith("balsi_kernel_diagram") and hasattr(m, "drive")]
        stats = [m.drive.stats for m in mods]
        row["pid"] = os.getpid()
        row["hits"] = sum(sum(s.cache_hits.values()) for s in stats)
        row["misses"] = sum(sum(s.cache_misses.values()) for s in stats)
        return row
