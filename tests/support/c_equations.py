"""Equations translated to C, compiled with gcc into a shared library and called by ctypes."""

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

from balsi.core.equations import parse_all
from balsi.core.equations_c import c_source

_ARRAY = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


def _wrappers(functions, prefix, tangents):
    out = []
    for f in functions:
        for suffix, names in (("", f.arguments), ("_d", f.arguments + tuple(f"d_{a}" for a in f.arguments))):
            if suffix and f.name not in tangents:
                continue
            params = ", ".join(f"double *{a}" for a in names)
            ret = "double" if f.returns and not suffix else "void"
            body = f"{prefix}{f.name}{suffix}({', '.join(names)})"
            out.append(f"{ret} ext_{f.name}{suffix}({params}) {{ {'return ' if ret == 'double' else ''}{body}; }}")
    return "\n".join(out)


class CEquations:
    """The C form of some equations: ``lib.name(*arrays)`` and ``lib.name_d(*arrays, *tangents)``."""

    def __init__(self, functions, tmp_path, prefix="eq_", tangents=()):
        if shutil.which("gcc") is None:
            pytest.skip("gcc is not installed")
        parsed = parse_all(functions)
        self.source = c_source(parsed, prefix, tangents=tangents) + "\n" + _wrappers(parsed, prefix, tangents) + "\n"
        c_file, lib_file = tmp_path / "equations.c", tmp_path / "libequations.so"
        c_file.write_text(self.source)
        cmd = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wshadow", "-Wconversion", "-fPIC",
               "-shared", str(c_file), "-o", str(lib_file), "-lm"]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        self.lib = ctypes.CDLL(str(lib_file))
        self.parsed = {f.name: f for f in parsed}

    def __call__(self, name, *arrays):
        """Call ``name`` (or ``name_d``) on float64 arrays (2-D ones are passed row-major)."""
        base = name[:-2] if name.endswith("_d") and name not in self.parsed else name
        fn = getattr(self.lib, f"ext_{name}")
        fn.argtypes = [_ARRAY] * len(arrays)
        fn.restype = ctypes.c_double if self.parsed[base].returns and base == name else None
        args = [np.ascontiguousarray(a, dtype=np.float64) for a in arrays]
        for a, original in zip(args, arrays, strict=True):
            if a is not original and isinstance(original, np.ndarray) and original.flags.writeable:
                raise ValueError("pass C-contiguous float64 arrays, so the outputs come back")
        return fn(*args)
