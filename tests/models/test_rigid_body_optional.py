"""Without pinocchio, RigidBodyModel says which extra to install (runs with or without it)."""

import builtins

import pytest

import balsi
from balsi.models import RigidBodyModel, robots


def test_without_pinocchio_the_error_names_the_extra(monkeypatch):
    real_import = builtins.__import__

    def no_pinocchio(name, *args, **kwargs):
        if name == "pinocchio" or name.startswith("pinocchio."):
            raise ImportError("No module named 'pinocchio'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pinocchio)
    with pytest.raises(ImportError, match=r"pip install balsi\[robots\]") as info:
        RigidBodyModel.from_urdf(robots.robot_path("ur5_like"))
    assert isinstance(info.value, balsi.MissingDependencyError)



def test_example_robot_data_robots_need_their_package(monkeypatch):
    import importlib.metadata

    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    with pytest.raises(balsi.MissingDependencyError, match="pip install example-robot-data"):
        robots.robot_path("panda")
    assert robots.available_robots() == ("two_link_planar", "three_link_spatial", "ur5_like")
    assert robots.robot_path("ur5_like").is_file()
