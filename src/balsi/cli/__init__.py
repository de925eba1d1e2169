"""Command line interface: ``balsi paper``, ``balsi fmu ...``, ``balsi tune``, ..."""

from .main import build_parser, main

__all__ = ["main", "build_parser"]
