"""A compiled C co-simulation host for FMI 2.0 FMUs, and a benchmark of balsi's master against it.

    python benchmarks/c_host.py [--stop 20] [--step 1e-3] [--repeat 3] [--simulate]

The host (``benchmarks/c_host/fmi2_host.c``, C99 on libc and libdl) steps connected
Co-Simulation FMUs with the schedule of :func:`balsi.fmi.cosimulate`; this module
builds it with the system C compiler into balsi's cache folder, unpacks the FMUs,
passes it the value references it needs (read here with fmpy) and parses its result.
:func:`run_c_host` is the entry point for other benchmarks.

The ``__main__`` builds the paper case (the built-in TwoLinkArm FMI 2.0 FMU as plant,
the BaLSIController FMU exported with the paper's settings), runs the C host and
:func:`balsi.fmi.cosimulate` on the same two FMUs back to back, and prints their
times, the ratio and how far their final values differ. ``--simulate`` also times
:func:`balsi.simulate` once on the ``paper-fmu`` scenario with the same plant FMU in
Co-Simulation at the same step (the controller and identifier then are balsi's Python
blocks). Times are wall-clock and process CPU time; the machine may be shared, so
compare ratios measured in one run.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import operator
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from balsi.core.checks import as_positive_scalar
from balsi.core.errors import FMUError, InvalidArgumentError, MissingDependencyError
from balsi.fmi.build import fmi_include_dir
from balsi.fmi.instance import is_numeric, is_real, numeric_variables, real_variables
from balsi.fmi.master import connect_by_name
from balsi.fmi.safety import extract_fmu
from balsi.fmi.ssp import check_step_fits
from balsi.scenario.fmu_cache import cache_dir

__all__ = [
    "HOST_SOURCE",
    "HOST_CFLAGS",
    "PAPER_START",
    "c_compiler",
    "build_host",
    "run_c_host",
    "run_units",
    "paper_fmus",
]

#: The C source of the host.
HOST_SOURCE = Path(__file__).resolve().parent / "c_host" / "fmi2_host.c"
#: Compiler flags (the host must build without a warning at these).
HOST_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic")
#: The paper's initial arm state, as start values of the TwoLinkArm FMU.
PAPER_START = {"q1": 0.0, "q2": math.pi / 6, "qd1": -0.4, "qd2": -0.1}
# FMI 2.0 types and the host's kind letters; Enumeration travels as an Integer.
_KINDS = {"Real": "r", "Integer": "i", "Enumeration": "i", "Boolean": "b"}


def c_compiler() -> str | None:
    """The C compiler the host is built with: ``$CC``, else ``cc``, else ``gcc`` (None if none is found).

    Examples
    --------
    >>> c_compiler() is None or Path(c_compiler()).is_file()
    True
    """
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name:
            path = shutil.which(name)
            if path:
                return path
    return None


def build_host(folder: str | os.PathLike[str] | None = None, *, compiler: str | None = None) -> Path:
    """Compile ``fmi2_host`` once; later calls return the cached executable.

    The executable lives in ``folder/<hash>/fmi2_host`` (default ``<balsi cache>/c_host``);
    the hash covers the source, the FMI headers, the flags and the compiler's version, so
    editing the source builds anew. The build is moved into place atomically.

    Parameters
    ----------
    folder : path-like, optional
        The cache folder.
    compiler : str, optional
        The C compiler (default :func:`c_compiler`).

    Returns
    -------
    pathlib.Path
        The executable.

    Raises
    ------
    MissingDependencyError
        If no C compiler is found.
    FMUError
        If the compiler fails or prints a warning.

    Examples
    --------
    >>> host = build_host()  # doctest: +SKIP
    >>> host.name
    'fmi2_host'
    """
    cc = shutil.which(compiler) if compiler else c_compiler()
    if cc is None:
        raise MissingDependencyError(f"no C compiler found ({compiler or '$CC, cc or gcc'}): install gcc to build "
                                     "the C co-simulation host")
    include = fmi_include_dir()
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    h = hashlib.sha256()
    for part in (HOST_SOURCE.read_bytes(), (include / "fmi2FunctionTypes.h").read_bytes(),
                 (include / "fmi2TypesPlatform.h").read_bytes(), " ".join(HOST_CFLAGS).encode(),
                 cc.encode(), version.encode()):
        h.update(part + b"\0")
    root = Path(folder) if folder is not None else cache_dir() / "c_host"
    target = root / h.hexdigest()[:16] / "fmi2_host"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".fmi2_host-", dir=target.parent)
    os.close(fd)
    try:
        cmd = [cc, *HOST_CFLAGS, f"-I{include}", str(HOST_SOURCE), "-o", tmp, "-ldl"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        output = (proc.stdout + proc.stderr).strip()
        if proc.returncode != 0 or output:
            raise FMUError(f"building the C host failed ({' '.join(cmd)}):\n{output}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def _number(value: Any, kind: str, where: str) -> str:
    """The text of a start value for the host (which reads it back with strtod)."""
    if kind in ("b", "i"):
        try:
            # int, bool, numpy integers and numpy bools; not 1.5 or "1"
            n = int(value) if isinstance(value, np.bool_) else operator.index(value)
        except TypeError:
            n = int(value) if isinstance(value, float) and value.is_integer() and kind == "i" else None
        if n is None or (kind == "b" and n not in (0, 1)) or not -2**31 <= n < 2**31:
            what = "a bool" if kind == "b" else "a 32-bit integer"
            raise InvalidArgumentError(f"{where}: expected {what}, got {value!r}")
        return str(n)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{where}: expected a real number, got {value!r}") from None
    return repr(x)  # the shortest round-trip text: the host reads back the same double


def run_units(
    units: Mapping[str, str | os.PathLike[str]],
    stop_time: float,
    step: float,
    *,
    connections: Sequence[tuple[str, str]] | None = None,
    start_values: Mapping[str, Mapping[str, Any]] | None = None,
    outputs: Sequence[str] | None = None,
    start_time: float = 0.0,
    host: str | os.PathLike[str] | None = None,
    workdir: str | os.PathLike[str] | None = None,
    timeout: float | None = None,
) -> dict[str, Any]:
    """Co-simulate FMI 2.0 Co-Simulation FMUs with the C host (arguments as :func:`balsi.fmi.cosimulate`).

    Parameters
    ----------
    units : mapping
        ``{unit name: FMU path}``, in the Gauss–Seidel order.
    stop_time, step, start_time : float
        The horizon and the communication step (a whole number of steps).
    connections : sequence of (str, str), optional
        ``("unit.output", "unit.input")`` pairs of Real variables; default
        :func:`balsi.fmi.connect_by_name`.
    start_values : mapping, optional
        ``{unit: {variable: value}}`` of Real, Integer, Enumeration or Boolean variables.
    outputs : sequence of str, optional
        ``"unit.variable"`` names whose final values are returned (default every numeric
        output of every unit).
    host : path-like, optional
        The executable (default :func:`build_host`).
    workdir : path-like, optional
        Where the FMUs are unpacked (removed afterwards).
    timeout : float, optional
        Seconds after which the host is killed.

    Returns
    -------
    dict
        ``outputs`` (``{"unit.variable": final value}``), ``loop_seconds`` (wall-clock
        time of the stepping loop), ``loop_cpu_seconds``, ``steps``, ``t_end`` and
        ``terminated`` (the unit that ended the run early, or None).

    Raises
    ------
    InvalidArgumentError
        For bad units, times, connections, start values or outputs.
    FMUError
        For an FMU the host cannot run (not FMI 2.0 Co-Simulation, no binary) or a failing host.

    Examples
    --------
    >>> res = run_units({"controller": "BaLSIController-fmi2.fmu", "arm": "TwoLinkArm-fmi2.fmu"},
    ...                 20.0, 1e-3, start_values={"arm": PAPER_START})  # doctest: +SKIP
    >>> res["outputs"]["controller.a1_hat"]  # doctest: +SKIP
    3.34
    """
    step = as_positive_scalar(step, "step")
    start_time = float(start_time)
    if not (math.isfinite(start_time) and math.isfinite(float(stop_time)) and float(stop_time) > start_time):
        raise InvalidArgumentError(f"need finite start_time < stop_time, got {start_time!r}, {stop_time!r}")
    check_step_fits(step, start_time, float(stop_time))
    if not units:
        raise InvalidArgumentError("units must name at least one FMU")
    for name in units:
        if not name or not all(ch.isalnum() or ch == "_" for ch in name):
            raise InvalidArgumentError(f"unit name {name!r}: use letters, digits and '_' only")
    start_values = dict(start_values or {})
    unknown = set(start_values) - set(units)
    if unknown:
        raise InvalidArgumentError(f"start_values for unknown units {sorted(unknown)}")
    exe = Path(host) if host is not None else build_host()
    extracted = []
    try:
        args = [str(exe), "--t0", repr(start_time), "--stop", repr(float(stop_time)), "--step", repr(step)]
        variables: dict[str, dict[str, Any]] = {}
        outs: dict[str, list[str]] = {}
        ins: dict[str, list[str]] = {}
        for name, path in units.items():
            fmu = extract_fmu(path, "cs", workdir=workdir)
            extracted.append(fmu)
            md = fmu.model_description
            if fmu.fmi_version != "2.0":
                raise FMUError(f"{Path(path).name}: the C host runs FMI 2.0 FMUs, this one is FMI {fmu.fmi_version}")
            if fmu.library is None or not fmu.library.is_file() or fmu.library.suffix != ".so":
                raise FMUError(f"{Path(path).name}: no linux64 binary for the C host")
            variables[name] = {v.name: v for v in md.modelVariables}
            outs[name] = [v.name for v in numeric_variables(md, "output")[0]]
            ins[name] = [v.name for v in real_variables(md, "input")[0]]
            args += ["--unit", name, str(fmu.directory), str(fmu.model_identifier), md.guid]
        for unit, values in start_values.items():
            for var, value in values.items():
                v = variables[unit].get(var)
                kind = _KINDS.get(v.type) if v is not None and is_numeric(v) else None
                if kind is None:
                    raise InvalidArgumentError(f"start_values[{unit!r}]: no Real, Integer or Boolean variable {var!r}")
                args += ["--start", unit, kind, str(v.valueReference), _number(value, kind, f"{unit}.{var}")]
        pairs = connect_by_name(outs, ins) if connections is None else list(connections)
        for src, dst in pairs:
            (su, sn), (du, dn) = _split(src, units), _split(dst, units)
            vs, vd = variables[su].get(sn), variables[du].get(dn)
            if vs is None or vs.causality != "output" or not is_real(vs):
                raise InvalidArgumentError(f"connection {src} -> {dst}: {src} is not a Real output of {su}")
            if vd is None or vd.causality != "input" or not is_real(vd):
                raise InvalidArgumentError(f"connection {src} -> {dst}: {dst} is not a Real input of {du}")
            args += ["--connect", su, str(vs.valueReference), du, str(vd.valueReference)]
        wanted = [f"{u}.{n}" for u in units for n in outs[u]] if outputs is None else list(outputs)
        for ref in wanted:
            unit, name = _split(ref, units)
            v = variables[unit].get(name)
            kind = _KINDS.get(v.type) if v is not None and is_numeric(v) else None
            if kind is None:
                raise InvalidArgumentError(f"outputs: {ref} is not a Real, Integer or Boolean variable of {unit}")
            args += ["--output", unit, kind, str(v.valueReference), ref]
        try:
            proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise FMUError(f"the C host did not finish within {timeout} s") from None
        if proc.returncode != 0:
            raise FMUError(f"the C host failed (exit status {proc.returncode}): {proc.stderr.strip()}")
        lines = proc.stdout.strip().splitlines()
        try:
            result = json.loads(lines[-1])
        except (IndexError, json.JSONDecodeError):
            raise FMUError(f"the C host printed no result line: {proc.stdout!r} {proc.stderr!r}") from None
        result["stderr"] = proc.stderr
        return result
    finally:
        for fmu in extracted:
            fmu.cleanup()


def _split(ref: str, units: Mapping[str, Any]) -> tuple[str, str]:
    unit, sep, name = ref.partition(".")
    if not sep or unit not in units:
        raise InvalidArgumentError(f"{ref!r} must be 'unit.variable' with unit in {list(units)}")
    return unit, name


def run_c_host(
    plant_fmu: str | os.PathLike[str],
    controller_fmu: str | os.PathLike[str],
    step: float,
    stop_time: float,
    start_values: Mapping[str, Mapping[str, Any]] | None = None,
    connections: Sequence[tuple[str, str]] | None = None,
    **kwargs: Any,
) -> dict[str, Any]:
    """The controller and plant loop in the C host: units ``"controller"`` then ``"arm"`` (Gauss–Seidel).

    The same order as balsi's master wants for a controller and a plant: the controller
    reads the plant's outputs at t_k and its torque is then set into the plant for the step.

    Parameters
    ----------
    plant_fmu, controller_fmu : path-like
        FMI 2.0 Co-Simulation FMUs (unit names ``"arm"`` and ``"controller"``).
    step, stop_time : float
        Communication step and end time (from 0 unless ``start_time`` is given).
    start_values : mapping, optional
        ``{"arm": {...}, "controller": {...}}``.
    connections : sequence of (str, str), optional
        Default: every input to the output of the same name (as :func:`balsi.fmi.cosimulate`).
    **kwargs
        ``outputs``, ``start_time``, ``host``, ``workdir``, ``timeout`` of :func:`run_units`.

    Returns
    -------
    dict
        As :func:`run_units`: ``outputs`` (final values), ``loop_seconds``, ``loop_cpu_seconds``, ...

    Examples
    --------
    >>> res = run_c_host("TwoLinkArm-fmi2.fmu", "BaLSIController-fmi2.fmu", 1e-3, 20.0,
    ...                  {"arm": PAPER_START})  # doctest: +SKIP
    >>> res["loop_seconds"] < 1.0  # doctest: +SKIP
    True
    """
    units = {"controller": controller_fmu, "arm": plant_fmu}
    return run_units(units, stop_time, step, connections=connections, start_values=start_values, **kwargs)


def paper_fmus(folder: str | os.PathLike[str]) -> tuple[Path, Path]:
    """(plant, controller): the built-in TwoLinkArm FMI 2.0 FMU and the paper's controller FMU.

    The plant comes from balsi's FMU cache (built on first use); the controller is
    built into ``folder`` with the start values of :func:`balsi.fmi.export_controller`'s
    defaults, the paper's settings (the Linux binary only).

    Parameters
    ----------
    folder : path-like
        Where the controller FMU is written.

    Examples
    --------
    >>> plant, controller = paper_fmus("fmus-out")  # doctest: +SKIP
    >>> controller.name
    'BaLSIController-fmi2.fmu'
    """
    from balsi.cases import paper_theta_hat0
    from balsi.fmi import export_controller
    from balsi.scenario.fmu_cache import builtin_fmu

    plant = builtin_fmu("builtin:TwoLinkArm-fmi2")
    (controller,) = export_controller(folder, fmi_versions=["2.0"], theta_hat0=paper_theta_hat0(), windows=False)
    return plant, controller.path


# -- the benchmark ---------------------------------------------------------------------


def _best(fn: Any, repeat: int) -> tuple[float, float, Any]:
    """(best wall time, best CPU time, last result) of ``repeat`` calls."""
    wall, cpu, out = math.inf, math.inf, None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        cpu = min(cpu, time.process_time() - c0)
        wall = min(wall, time.perf_counter() - w0)
    return wall, cpu, out


def main(argv: Sequence[str] | None = None) -> int:
    import balsi
    from balsi.fmi import cosimulate

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=20.0)
    parser.add_argument("--step", type=float, default=1e-3)
    parser.add_argument("--repeat", type=int, default=3, help="best of N runs of each")
    parser.add_argument("--simulate", action="store_true",
                        help="also time balsi.simulate on the paper-fmu scenario with the plant in Co-Simulation")
    args = parser.parse_args(argv)
    host = build_host()
    print(f"C host: {host}")
    with tempfile.TemporaryDirectory(prefix="balsi-c-host-") as tmp:
        plant, controller = paper_fmus(tmp)
        units = {"controller": controller, "arm": plant}
        start = {"arm": PAPER_START}
        c_runs = [run_c_host(plant, controller, args.step, args.stop, start, host=host) for _ in range(args.repeat)]
        c_wall = min(r["loop_seconds"] for r in c_runs)
        c_cpu = min(r["loop_cpu_seconds"] for r in c_runs)
        c_total, _, _ = _best(lambda: run_c_host(plant, controller, args.step, args.stop, start, host=host), 1)
        py_wall, py_cpu, py = _best(lambda: cosimulate(units, args.stop, args.step, start_values=start), args.repeat)
        # balsi's set-up (unpacking, validation, instantiation) measured with a one-step run
        one = check_step_fits(args.step, 0.0, args.stop)
        setup_wall, _, _ = _best(lambda: cosimulate(units, args.step, args.step, start_values=start), args.repeat)
        if args.simulate:
            case = _paper_cs_case(args.step, args.stop)
            sim_wall, sim_cpu, sim = _best(lambda: balsi.simulate(case), 1)
    worst = max(abs(py[k][-1] - v) for k, v in c_runs[-1]["outputs"].items())
    print(f"paper case, FMI 2.0 CS, {one} steps of h = {args.step:g} to t = {args.stop:g} (best of {args.repeat})")
    print(f"  C host, stepping loop only          wall {c_wall:9.4f} s   CPU {c_cpu:9.4f} s")
    print(f"  C host, whole run (unpack, start)   wall {c_total:9.4f} s")
    print(f"  balsi.fmi.cosimulate, whole run     wall {py_wall:9.4f} s   CPU {py_cpu:9.4f} s   "
          f"(set-up: {setup_wall:.4f} s wall)")
    print(f"  ratio cosimulate / C loop: wall {py_wall / c_wall:7.1f}x   CPU {py_cpu / c_cpu:7.1f}x   "
          f"(without the set-up: {(py_wall - setup_wall) / c_wall:.1f}x wall)")
    print(f"  largest difference of the final outputs (C host against cosimulate): {worst:.3g}")
    for name in ("controller.a1_hat", "controller.a2_hat", "controller.a3_hat", "controller.a4_hat", "arm.q1",
                 "arm.q2", "controller.n_updates"):
        print(f"    {name:22s} C {c_runs[-1]['outputs'][name]: .17g}   cosimulate {py[name][-1]: .17g}")
    if args.simulate:
        theta = [e.info["theta_after"] for e in sim.events if e.block == "identifier"][-1]
        print(f"  balsi.simulate, paper-fmu, CS plant wall {sim_wall:9.4f} s   CPU {sim_cpu:9.4f} s")
        print(f"  ratio simulate / C loop: wall {sim_wall / c_wall:7.1f}x   CPU {sim_cpu / c_cpu:7.1f}x")
        print(f"    balsi.simulate's final a1..a4: {', '.join(f'{x:.6g}' for x in theta[:4])}")
    return 0


def _paper_cs_case(step: float, stop: float) -> Any:
    """The paper-fmu scenario with the built-in arm FMU in Co-Simulation at communication step ``step``."""
    from balsi.scenario import load_scenario

    scenario = load_scenario("paper-fmu").replace(
        {"plant.interface": "cs", "plant.step": step, "simulation.horizon": stop})
    return scenario.build()


if __name__ == "__main__":
    sys.exit(main())
