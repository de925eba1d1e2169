"""Session fixtures for the FMI tests: every FMU built once per test session from fmus/.

Import the fixtures into a test module with ``from fmi_fixtures import fmus``.
Under pytest-xdist the workers share one build folder in the session's temporary
root: the first worker builds (under a file lock), the others wait and reuse it.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from balsi.cases import paper_theta_hat0
from balsi.fmi import build_fmu, build_fmus, export_controller

#: Test and plant models built by the fixture.
MODELS = ("TwoLinkArm", "BouncingBall", "LinearSystem", "Terminator")
VERSIONS = ("2.0", "3.0")
#: Models built with their Windows DLL as well.
WINDOWS_MODELS = ("TwoLinkArm", "BouncingBall")
#: A test FMU without continuous states (tests/fmu_sources/Counter).
COUNTER_SOURCES = Path(__file__).resolve().parents[1] / "fmu_sources" / "Counter"
#: The paper's initial arm state as FMU start values.
PAPER_START = {"q1": 0.0, "q2": math.pi / 6, "qd1": -0.4, "qd2": -0.1}


class BuiltFMUs:
    """Paths of the FMUs built for the session, and what the compiler printed."""

    def __init__(self, folder: Path, outputs: dict[str, str]) -> None:
        self.folder = folder
        self.compiler_outputs = outputs  # {file name: compiler output}

    def path(self, model: str, version: str) -> Path:
        return self.folder / f"{model}-fmi{version[0]}.fmu"

    def all_paths(self) -> list[Path]:
        return [self.folder / name for name in sorted(self.compiler_outputs)]


def _build(folder: Path) -> dict[str, str]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a compiler warning fails the build here
        # Windows DLLs (when the cross compiler is there) only where test_fmi_windows reads them
        results = build_fmus(folder, models=WINDOWS_MODELS, fmi_versions=VERSIONS)
        results += build_fmus(folder, models=[m for m in MODELS if m not in WINDOWS_MODELS], fmi_versions=VERSIONS,
                              windows=False)
        results += export_controller(folder, theta_hat0=paper_theta_hat0())
        results += [build_fmu(COUNTER_SOURCES, folder, v, windows=False) for v in VERSIONS]
        results += [build_fmu("StepWatchdog", folder, v, windows=False) for v in VERSIONS]  # Model Exchange only
    return {r.path.name: r.compiler_output for r in results}


@pytest.fixture(scope="session")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> BuiltFMUs:
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # shared by the workers of this session only
    folder = base / "balsi-fmus"
    with open(base / "balsi-fmus.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        manifest = folder / "manifest.json"
        if not manifest.is_file():
            folder.mkdir(exist_ok=True)
            manifest.write_text(json.dumps(_build(folder)))
        outputs = json.loads(manifest.read_text())
    return BuiltFMUs(folder, outputs)


def comm_samples(res, times: np.ndarray, names: list[str]) -> np.ndarray:
    """Outputs of a co-simulation block at communication points (the last sample at each time)."""
    Y = np.array([res.output(n) for n in names])
    idx = []
    for t in times:
        hits = np.flatnonzero(np.abs(res.t - t) <= 1e-9 * max(1.0, abs(t)))
        assert hits.size, f"no sample at t={t}"
        idx.append(hits[-1])
    return Y[:, idx]
