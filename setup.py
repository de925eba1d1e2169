"""Packaging hook: ship the FMU C sources inside the package.

The sources live in ``fmus/`` at the top of the repository (beside ``src/``, so their layout
mirrors the FMI reference models'); a wheel copies them to ``balsi/fmi/fmu_sources`` so an
installed balsi builds and exports FMUs without a clone. Everything else is in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

FMU_SOURCES = Path(__file__).resolve().parent / "fmus"
PACKAGED_AS = Path("balsi", "fmi", "fmu_sources")


class BuildPyWithFMUSources(build_py):
    """build_py that also copies ``fmus/`` (C sources, model.toml, README) into the build."""

    def run(self) -> None:
        super().run()
        if not (FMU_SOURCES / "common" / "model.h").is_file():
            raise RuntimeError(f"FMU sources missing in {FMU_SOURCES}: the wheel would be unable to build FMUs")
        target = Path(self.build_lib) / PACKAGED_AS
        shutil.copytree(FMU_SOURCES, target, dirs_exist_ok=True,
                        ignore=shutil.ignore_patterns("*.fmu", "*.o", "*.so", "*.dll", "__pycache__", "build"))


setup(cmdclass={"build_py": BuildPyWithFMUSources})
