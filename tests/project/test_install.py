"""balsi installed as a user installs it (not editable), run with no clone in sight.

A copy of the tracked files is installed with pip into a fresh virtual environment, the
copy is deleted, and the commands a newcomer runs are run from an empty folder. The
dependencies come from the environment running the tests (a ``.pth`` file adds its
site-packages *after* the install, so pip builds the wheel exactly as for a user, in an
isolated build environment); balsi itself must resolve to the fresh install.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


def _copy_tracked_files(target: Path) -> None:
    """Copy what a clone holds (git's tracked files), nothing built or cached."""
    listed = subprocess.run(["git", "-C", str(REPO), "ls-files", "-z"], capture_output=True, check=False)
    if listed.returncode != 0:
        pytest.skip("not a git checkout: cannot tell the tracked files from build products")
    for name in listed.stdout.decode().split("\0"):
        if name and (REPO / name).is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, target / name)


def _clean_env(cache: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "BALSI_FMU_SOURCES", "VIRTUAL_ENV")}
    env["BALSI_CACHE_DIR"] = str(cache)  # a cold cache: nothing built for the clone is reused
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    root = tmp_path_factory.mktemp("install")
    copy, venv = root / "clone", root / "venv"
    _copy_tracked_files(copy)
    env = _clean_env(root / "cache")
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, env=env)
    python = venv / "bin" / "python"
    pip = subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", str(copy)],
                         capture_output=True, text=True, env=env)
    assert pip.returncode == 0, pip.stdout[-3000:] + pip.stderr[-3000:]
    shutil.rmtree(copy)
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True, env=env).stdout.strip()
    deps = sysconfig.get_paths()["purelib"]
    Path(purelib, "balsi_test_dependencies.pth").write_text(f"import site; site.addsitedir({deps!r})\n")
    return venv, env


def _balsi(installed: tuple[Path, dict[str, str]], cwd: Path, *args: str) -> subprocess.CompletedProcess:
    venv, env = installed
    done = subprocess.run([str(venv / "bin" / "balsi"), *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=900)
    assert done.returncode == 0, f"balsi {' '.join(args)} failed:\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done


def test_balsi_resolves_to_the_installed_copy(installed, tmp_path):
    venv, env = installed
    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import balsi; print(balsi.__file__)"],
                           cwd=tmp_path, capture_output=True, text=True, check=True, env=env).stdout
    assert Path(where.strip()).is_relative_to(venv), where
    assert not Path(where.strip()).is_relative_to(REPO), where


def test_the_wheel_carries_the_fmu_sources(installed):
    venv, _ = installed
    packaged = list(venv.glob("lib/python*/site-packages/balsi/fmi/fmu_sources"))
    assert len(packaged) == 1
    for part in ("common/model.h", "common/fmi2_glue.c", "common/fmi3_glue.c", "models/TwoLinkArm/model.c",
                 "models/BaLSIController/model.c", "testing/BouncingBall/model.toml"):
        assert (packaged[0] / part).is_file(), part


@pytest.mark.parametrize(
    "args, expected",
    [
        (("paper", "--out", "paper"), ["paper/summary.json", "paper/fig2_estimates.png"]),
        (("run", "paper-fmu", "--out", "paper-fmu"), ["paper-fmu/summary.json"]),
        (("fmu", "build", "--out", "fmus"), ["fmus/TwoLinkArm-fmi2.fmu", "fmus/TwoLinkArm-fmi3.fmu"]),
        (("fmu", "export-controller", "three-link", "--out", "controller"), ["controller/BaLSIController-fmi2.fmu"]),
        (("fmu", "export-plant", "three-link", "--out", "plant"), ["plant/ThreeLinkPlant-fmi3.fmu"]),
        (("run", "three-link", "--out", "three-link"), ["three-link/summary.json"]),
    ],
    ids=["paper", "run-paper-fmu", "fmu-build", "export-controller", "export-plant", "run-three-link"],
)
def test_newcomer_commands_run_outside_a_clone(installed, tmp_path, args, expected):
    _balsi(installed, tmp_path, *args)
    for name in expected:
        assert (tmp_path / name).is_file(), f"balsi {' '.join(args)} did not write {name}"
