"""The how-to's own block with a kernel (docs/howto/speed.md) runs compiled and is right."""

from __future__ import annotations

import importlib
import re
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

import balsi

DOC = Path(__file__).resolve().parents[2] / "docs" / "howto" / "speed.md"


def load_example(tmp_path: Path):  # type: ignore[no-untyped-def]
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    source = next(b for b in blocks if b.startswith("# my_blocks.py"))
    (tmp_path / "my_blocks.py").write_text(source)
    sys.path.insert(0, str(tmp_path))
    try:
        sys.modules.pop("my_blocks", None)
        return importlib.import_module("my_blocks")
    finally:
        sys.path.remove(str(tmp_path))


def test_the_spring_of_the_how_to_runs_compiled_and_meets_its_analytic_solution(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = load_example(tmp_path)
    k, c, m, limit, f = 4.0, 0.4, 1.0, 0.5, 3.0
    res = balsi.simulate(mod.spring(k, c, m, limit), [0.0, 0.0], 10.0, inputs=[f], backend="compiled")
    ref = balsi.simulate(mod.spring(k, c, m, limit), [0.0, 0.0], 10.0, inputs=[f], backend="python")
    assert res.stats["backend"] == "compiled"
    # s(t) = f/k (1 - e^{-ζωt}(cos ωd t + ζω/ωd sin ωd t)) until the first event
    wn = np.sqrt(k / m)
    zeta = c / (2 * np.sqrt(k * m))
    wd = wn * np.sqrt(1 - zeta**2)

    def s(t):  # type: ignore[no-untyped-def]
        return f / k * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))

    t_hit = brentq(lambda t: s(t) - limit, 0.0, 1.0)
    assert res.events[0].name == "limit"
    assert abs(res.events[0].t - t_hit) < 1e-9
    np.testing.assert_allclose([e.t for e in res.events], [e.t for e in ref.events], rtol=0, atol=1e-8)
