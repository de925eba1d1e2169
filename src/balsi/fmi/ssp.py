"""The closed loop as an SSP archive: plant FMU, controller FMU, connections, parameter values.

:func:`export_loop` writes ``BaLSILoop.ssp`` in the Modelica Association's System
Structure and Parameterization format (SSP 1.0): ``SystemStructure.ssd`` at the top,
the two co-simulation FMUs under ``resources/``. The SSD lists both components with
their connectors, the connections (the plant's ``q{i}, qd{i}`` and, optionally,
``tau{i}_applied`` to the controller, the controller's ``tau{i}`` to the plant),
inline parameter values (``ssv:ParameterSet``: the controller's configuration and
the plant's parameters; the plant's initial state is baked into its FMU's start values,
since SSP tools apply parameter values to parameters and inputs) and a default experiment whose annotations give
the communication step (balsi's own, and the Open Simulation Platform's
``FixedStepAlgorithm`` that libcosim reads).

:func:`load_ssp` reads such an archive (or any SSP 1.0 archive of co-simulation FMUs
with real connections and inline parameter values) back into a balsi diagram: one
:class:`~balsi.fmi.CoSimulationBlock` per component, in the SSD's order (which is
the order of the Gauss–Seidel steps at each communication point), connected as the
SSD says; inputs without a connection are held at their parameter or start value.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ..core.checks import as_positive_scalar, reject_unknown
from ..core.errors import FMUError, InvalidArgumentError
from ..core.files import atomic_write
from .build import fmu_filename

__all__ = ["export_loop", "load_ssp", "SSPLoop", "system_structure", "check_step_fits", "SSP_FILENAME",
           "loop_connections"]

#: File written by :func:`export_loop`.
SSP_FILENAME = "BaLSILoop.ssp"
_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
_BALSI_ANNOTATION = "org.balsi.cosimulation"
_BALSI_NS = "urn:balsi:ssp:cosimulation:1"
_OSP_ANNOTATION = "com.opensimulationplatform"
_OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_FMU_TYPE = "application/x-fmu-sharedlibrary"
_TYPES = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer", "Boolean": "Boolean"}


def _num(x: float) -> str:
    return repr(float(x))


def _value_xml(kind: str, value: Any) -> str:
    if kind == "Boolean":
        return f'<ssv:Boolean value="{"true" if value in (True, "true", 1) else "false"}"/>'
    if kind == "Integer":
        return f'<ssv:Integer value="{int(value)}"/>'
    return f'<ssv:Real value="{_num(value)}"/>'


def _component_xml(name: str, source: str, md: Any, values: Mapping[str, Any]) -> list[str]:
    variables = {v.name: v for v in md.modelVariables}
    lines = [f"      <ssd:Component name={quoteattr(name)} type={quoteattr(_FMU_TYPE)} source={quoteattr(source)}>",
             "        <ssd:Connectors>"]
    for v in md.modelVariables:
        kind = _TYPES.get(v.type)
        if kind is None:
            continue
        if v.causality in ("input", "output") or v.name in values:
            causality = v.causality if v.causality in ("input", "output") else "parameter"
            lines.append(f"          <ssd:Connector name={quoteattr(v.name)} kind={quoteattr(causality)}>"
                         f"<ssc:{kind}/></ssd:Connector>")
    lines.append("        </ssd:Connectors>")
    if values:
        lines += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>",
                  "            <ssd:ParameterValues>",
                  f'              <ssv:ParameterSet version="1.0" name={quoteattr(name)}>',
                  "                <ssv:Parameters>"]
        for pname, value in values.items():
            lines.append(f"                  <ssv:Parameter name={quoteattr(pname)}>"
                         f"{_value_xml(_TYPES[variables[pname].type], value)}</ssv:Parameter>")
        lines += ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                  "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>",
                  "        </ssd:ParameterBindings>"]
    lines.append("      </ssd:Component>")
    return lines


def system_structure(components: Sequence[tuple[str, str, Any, Mapping[str, Any]]],
                     connections: Sequence[tuple[str, str]], step: float, start_time: float,
                     stop_time: float, name: str = "BaLSILoop") -> str:
    """The ``SystemStructure.ssd`` text (SSP 1.0) of connected co-simulation FMUs.

    Parameters
    ----------
    components : sequence of (name, source, model description, parameter values)
        ``source`` is the FMU's path inside the archive; the values become an inline
        ``ssv:ParameterSet``.
    connections : sequence of (str, str)
        ``("component.output", "component.input")``.
    step, start_time, stop_time : float
        The communication step and the default experiment.
    name : str
        System name.

    Returns
    -------
    str

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> md = NS(modelVariables=[NS(name="y", type="Real", causality="output")])
    >>> "ssd:Connection" in system_structure([("a", "resources/a.fmu", md, {})], [("a.y", "a.y")], 0.1, 0.0, 1.0)
    True
    """
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription xmlns:ssd="{_NS["ssd"]}" xmlns:ssc="{_NS["ssc"]}" '
             f'xmlns:ssv="{_NS["ssv"]}" xmlns:osp="{_OSP_NS}" xmlns:balsi="{_BALSI_NS}" '
             f'version="1.0" name={quoteattr(name)} generationTool="balsi">',
             f"  <ssd:System name={quoteattr(name)}>", "    <ssd:Elements>"]
    for comp in components:
        lines += _component_xml(*comp)
    lines += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for src, dst in connections:
        (se, sc), (de, dc) = src.split(".", 1), dst.split(".", 1)
        lines.append(f"      <ssd:Connection startElement={quoteattr(se)} startConnector={quoteattr(sc)} "
                     f"endElement={quoteattr(de)} endConnector={quoteattr(dc)}/>")
    lines += ["    </ssd:Connections>", "  </ssd:System>",
              f'  <ssd:DefaultExperiment startTime="{_num(start_time)}" stopTime="{_num(stop_time)}">',
              "    <ssd:Annotations>",
              f'      <ssc:Annotation type="{_BALSI_ANNOTATION}">'
              f'<balsi:CoSimulation communicationStep="{_num(step)}" '
              f'schedule="gauss-seidel"/></ssc:Annotation>',
              # libcosim reads the prefixes literally and wants no attribute on osp:Algorithm
              f'      <ssc:Annotation type="{_OSP_ANNOTATION}"><osp:Algorithm>'
              f'<osp:FixedStepAlgorithm baseStepSize="{_num(step)}"/></osp:Algorithm></ssc:Annotation>',
              "    </ssd:Annotations>", "  </ssd:DefaultExperiment>", "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


def loop_connections(n_dof: int, applied: bool = True) -> tuple[tuple[str, str], ...]:
    """``(source, destination)`` connections of the exported loop, as ``"component.connector"``.

    The plant's ``q{i}``, ``qd{i}`` (and, with ``applied``, ``tau{i}_applied``) to the
    controller, the controller's ``tau{i}`` to the plant.

    Examples
    --------
    >>> loop_connections(1, applied=False)
    (('plant.q1', 'controller.q1'), ('plant.qd1', 'controller.qd1'), ('controller.tau1', 'plant.tau1'))
    """
    idx = range(1, n_dof + 1)
    names = [f"q{i}" for i in idx] + [f"qd{i}" for i in idx] + ([f"tau{i}_applied" for i in idx] if applied else [])
    forward = tuple((f"plant.{n}", f"controller.{n}") for n in names)
    return forward + tuple((f"controller.tau{i}", f"plant.tau{i}") for i in idx)


def _parameter_values(md: Any) -> dict[str, Any]:
    """The start values of an FMU's parameters, typed (Integer as int, Boolean as bool)."""
    out: dict[str, Any] = {}
    for v in md.modelVariables:
        if v.causality != "parameter":
            continue
        if v.type in ("Integer", "Int32"):
            out[v.name] = int(v.start)
        elif v.type == "Boolean":
            out[v.name] = v.start in (True, "true", "1", 1)
        else:
            out[v.name] = float(v.start)
    return out


def _write_archive(target: Path, ssd: str, members: Sequence[tuple[Path, str]]) -> None:
    with atomic_write(target, "wb") as fh, zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        info = zipfile.ZipInfo("SystemStructure.ssd", date_time=(1980, 1, 1, 0, 0, 0))
        info.compress_type = zipfile.ZIP_DEFLATED
        zf.writestr(info, ssd.encode("utf-8"))
        for path, member in members:
            info = zipfile.ZipInfo(member, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_STORED  # an FMU is already compressed
            zf.writestr(info, Path(path).read_bytes())


def _initial_state(q0: Any, qd0: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    from ..core.checks import as_vector

    out = []
    for value, name in ((q0, "q0"), (qd0, "qd0")):
        vec = np.zeros(n) if value is None else np.array(as_vector(value, name, n), dtype=float)
        if not np.isfinite(vec).all():
            raise InvalidArgumentError(f"{name}: expected {n} finite numbers, got {vec.tolist()}")
        out.append(vec)
    return out[0], out[1]


def export_loop(
    out_dir: str | os.PathLike[str],
    case: Any = None,
    *,
    plant: Any = None,
    q0: Any = None,
    qd0: Any = None,
    step: float = 1e-3,
    stop_time: float | None = None,
    fmi_version: str = "2.0",
    applied: bool = True,
    sources: str | os.PathLike[str] | None = None,
    compiler: str | None = None,
    **options: Any,
) -> Path:
    """Write the closed loop (plant FMU, controller FMU, connections, parameters) as ``BaLSILoop.ssp``.

    Parameters
    ----------
    out_dir : path-like
        Output folder (created if missing).
    case : balsi.scenario.Case or Scenario, optional
        The loop whose controller is exported (:func:`balsi.fmi.export_controller`); None:
        the paper's two-link controller from the older keyword ``options``.
    plant : EulerLagrangeModel, optional
        The plant, written as an FMU by :func:`balsi.fmi.export_plant` (default: the
        controller's model, i.e. a plant with the model's true parameters).
    q0, qd0 : array_like, optional
        The plant's initial state (start values baked into its FMU; SSP tools apply
        parameter values to parameters and inputs only). Default zeros.
    step : float
        Communication step h written into the default experiment (stop_time must be a multiple).
    stop_time : float, optional
        End of the default experiment (default the case's horizon).
    fmi_version : {"2.0", "3.0"}
        Standard of both FMUs (libcosim reads FMI 2.0 only).
    applied : bool
        Also connect the plant's ``tau{i}_applied`` to the controller (not needed for
        exactness: see ``fmus/README.md``).
    sources, compiler
        As for :func:`balsi.fmi.build_fmu`.
    **options
        As for :func:`balsi.fmi.export.controller_config` (the controller's configuration).

    Returns
    -------
    pathlib.Path
        The archive.

    Raises
    ------
    InvalidArgumentError
        For a step that does not fit the horizon, a bad initial state, or bad controller
        options (before anything is built).
    FMUError
        For a loop or plant that has no FMU form.

    Examples
    --------
    >>> import tempfile, balsi
    >>> export_loop(tempfile.mkdtemp(), balsi.load_scenario("paper"), step=1e-2).name  # doctest: +SKIP
    'BaLSILoop.ssp'
    """
    from .export import CONTROLLER_MODEL, controller_config, export_controller, start_values
    from .export_plant import export_plant

    cfg = controller_config(case, **options)
    step = as_positive_scalar(step, "step")
    stop_time = as_positive_scalar(cfg.horizon if stop_time is None else stop_time, "stop_time")
    check_step_fits(step, 0.0, stop_time)
    plant = cfg.model if plant is None else plant
    if int(getattr(plant, "n_dof", -1)) != cfg.n_dof:
        raise InvalidArgumentError(f"plant: expected a model with {cfg.n_dof} joints, got {plant!r}")
    start_q, start_qd = _initial_state(q0, qd0, cfg.n_dof)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"out_dir: expected a folder, got the file {out}")
    out.mkdir(parents=True, exist_ok=True)
    from fmpy import read_model_description

    with tempfile.TemporaryDirectory(prefix="balsi-ssp-") as tmp:
        (ctrl,) = export_controller(tmp, case, fmi_versions=[fmi_version], sources=sources, compiler=compiler,
                                    **options)
        (plant_fmu,) = export_plant(plant, tmp, q0=start_q, qd0=start_qd, fmi_versions=[fmi_version],
                                    cs_step=min(step, 1e-3), sources=sources, compiler=compiler)
        plant_md = read_model_description(str(plant_fmu.path))
        components = [
            ("controller", f"resources/{fmu_filename(CONTROLLER_MODEL, fmi_version)}",
             read_model_description(str(ctrl.path)), start_values(cfg)),
            ("plant", f"resources/{plant_fmu.path.name}", plant_md, _parameter_values(plant_md)),
        ]
        ssd = system_structure(components, loop_connections(cfg.n_dof, applied), step, 0.0, stop_time)
        target = out / SSP_FILENAME
        _write_archive(target, ssd, [(ctrl.path, components[0][1]), (plant_fmu.path, components[1][1])])
    return target


def check_step_fits(step: float, start_time: float, stop_time: float) -> int:
    """The number of communication steps in [start_time, stop_time]; refuse a step that does not fit.

    Parameters
    ----------
    step, start_time, stop_time : float
        The communication step and the horizon.

    Returns
    -------
    int

    Raises
    ------
    InvalidArgumentError
        If stop_time - start_time is not a whole number of steps (to 1e-9 relative).

    Examples
    --------
    >>> check_step_fits(0.01, 0.0, 20.0)
    2000
    >>> check_step_fits(0.3, 0.0, 1.0)
    Traceback (most recent call last):
    ...
    balsi.core.errors.InvalidArgumentError: the communication step 0.3 does not fit the horizon [0, 1]
    (3.33333 steps); use a step that divides 1, e.g. 0.333333 or 0.25
    """
    span = float(stop_time) - float(start_time)
    n = span / step
    k = int(round(n))
    if k < 1 or abs(k * step - span) > 1e-9 * max(1.0, abs(float(stop_time))):
        lo, hi = max(1, math.floor(n)), math.ceil(n) if math.ceil(n) > max(1, math.floor(n)) else math.floor(n) + 1
        raise InvalidArgumentError(
            f"the communication step {step:g} does not fit the horizon [{start_time:g}, {stop_time:g}] "
            f"({n:g} steps); use a step that divides {span:g}, e.g. {span / lo:g} or {span / hi:g}"
        )
    return k


@dataclass
class SSPLoop:
    """An SSP archive loaded as a balsi diagram (made by :func:`load_ssp`).

    Parameters
    ----------
    diagram : control.InterconnectedSystem
        The connected co-simulation blocks; outputs ``<component>_<output>`` for every
        output of every component. Simulate it with ``balsi.simulate(loop.diagram,
        horizon=loop.stop_time)``.
    blocks : dict
        ``{component: CoSimulationBlock}`` in the SSD's order.
    connections : list of (str, str)
        ``("component.output", "component.input")`` as in the SSD.
    parameters : dict
        ``{component: {name: value}}`` from the inline parameter sets.
    step, start_time, stop_time : float
        Communication step and default experiment.
    folder : pathlib.Path
        Where the FMUs were unpacked (removed by :meth:`close`).

    Examples
    --------
    >>> with load_ssp("BaLSILoop.ssp") as loop:  # doctest: +SKIP
    ...     res = balsi.simulate(loop.diagram, horizon=loop.stop_time)
    """

    diagram: Any
    blocks: dict[str, Any]
    connections: list[tuple[str, str]]
    parameters: dict[str, dict[str, Any]]
    step: float
    start_time: float
    stop_time: float
    folder: Path
    _closed: bool = field(default=False, repr=False)

    def close(self) -> None:
        """Close every block and remove the unpacked FMUs."""
        if self._closed:
            return
        self._closed = True
        for b in self.blocks.values():
            b.close()
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> SSPLoop:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _q(tag: str) -> str:
    prefix, _, local = tag.partition(":")
    return f"{{{_NS[prefix]}}}{local}"


def _parse_value(elem: ET.Element, where: str) -> Any:
    for kind in ("Real", "Integer", "Boolean"):
        v = elem.find(_q(f"ssv:{kind}"))
        if v is not None:
            text = v.get("value")
            if text is None:
                break
            if kind == "Real":
                return float(text)
            if kind == "Integer":
                return int(text)
            if text not in ("true", "false", "1", "0"):
                raise FMUError(f"{where}: Boolean value must be true or false, got {text!r}")
            return text in ("true", "1")
    raise FMUError(f"{where}: only Real, Integer and Boolean parameter values are supported")


def _step_from_annotations(root: ET.Element) -> float | None:
    exp = root.find(_q("ssd:DefaultExperiment"))
    if exp is None:
        return None
    for ann in exp.iter(_q("ssc:Annotation")):
        for child in ann.iter():
            for attr in ("communicationStep", "baseStepSize"):
                if child.get(attr) is not None:
                    return float(child.get(attr))  # type: ignore[arg-type]
    return None


def load_ssp(path: str | os.PathLike[str], *, step: float | None = None,
             workdir: str | os.PathLike[str] | None = None, **kwargs: Any) -> SSPLoop:
    """Read an SSP 1.0 archive of co-simulation FMUs into a balsi diagram.

    Parameters
    ----------
    path : path-like
        The ``.ssp`` file.
    step : float, optional
        Communication step; default the one in the default experiment's annotations.
    workdir : path-like, optional
        Where to unpack the FMUs (default a temporary folder).

    Returns
    -------
    SSPLoop

    Raises
    ------
    FMUError
        For an archive that is not a valid SSP of FMUs (unsafe member names included).
    InvalidArgumentError
        For a step that is missing, non-positive or does not fit the default experiment.

    Examples
    --------
    >>> loop = load_ssp("BaLSILoop.ssp")  # doctest: +SKIP
    >>> list(loop.blocks), loop.step  # doctest: +SKIP
    (['controller', 'arm'], 0.001)
    """
    from .blocks import load

    reject_unknown(kwargs, "load_ssp")
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise FMUError(f"{path}: not an SSP archive (not a zip file)")
    folder = Path(tempfile.mkdtemp(prefix="balsi-ssp-", dir=workdir))
    blocks: dict[str, Any] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            root, system = _read_ssd(zf, path)
            comps = _unpack_components(zf, system, folder, path)
        pairs = _connection_pairs(system, path)
        h, t0, t1 = _experiment(root, step, path)
        for name, fmu_path, values in comps:
            blocks[name] = load(fmu_path, "cs", name=name, step=h, start_values=values)
        diagram = _diagram(blocks, pairs, {n: v for n, _, v in comps}, root.get("name") or "ssp", path)
        return SSPLoop(diagram, blocks, [tuple(p) for p in pairs], {n: v for n, _, v in comps},  # type: ignore[misc]
                       h, t0, t1, folder)
    except BaseException:
        for b in blocks.values():
            b.close()
        shutil.rmtree(folder, ignore_errors=True)
        raise


def _read_ssd(zf: zipfile.ZipFile, path: Path) -> tuple[ET.Element, ET.Element]:
    """The SSD's root element and its System, checked to be an SSP 1.0 system structure."""
    try:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    except KeyError:
        raise FMUError(f"{path}: no SystemStructure.ssd at the top of the archive") from None
    except ET.ParseError as exc:
        raise FMUError(f"{path}: SystemStructure.ssd is not valid XML: {exc}") from exc
    if root.tag != _q("ssd:SystemStructureDescription"):
        raise FMUError(f"{path}: SystemStructure.ssd is not an SSP 1.0 SystemStructureDescription")
    system = root.find(_q("ssd:System"))
    if system is None:
        raise FMUError(f"{path}: the SSD has no System")
    return root, system


def _unpack_components(
    zf: zipfile.ZipFile, system: ET.Element, folder: Path, path: Path
) -> list[tuple[str, Path, dict[str, Any]]]:
    """``(name, unpacked FMU, inline parameter values)`` of every component, in the SSD's order."""
    comps: list[tuple[str, Path, dict[str, Any]]] = []
    for comp in system.iter(_q("ssd:Component")):
        name, source = comp.get("name"), comp.get("source")
        if not name or not source:
            raise FMUError(f"{path}: a component without name or source")
        if comp.get("type", _FMU_TYPE) != _FMU_TYPE:
            raise FMUError(f"{path}: component {name} is of type {comp.get('type')}, not an FMU")
        member = PurePosixPath(source)
        if member.is_absolute() or ".." in member.parts or source not in zf.namelist():
            raise FMUError(f"{path}: component {name}: source {source!r} is not a file inside the archive")
        values: dict[str, Any] = {}
        for par in comp.iter(_q("ssv:Parameter")):
            values[str(par.get("name"))] = _parse_value(par, f"{path}: {name}.{par.get('name')}")
        for binding in comp.iter(_q("ssd:ParameterBinding")):
            if binding.get("source"):
                raise FMUError(f"{path}: component {name}: external parameter files are not supported")
        target = folder / f"{len(comps)}-{member.name}"
        target.write_bytes(zf.read(source))
        comps.append((name, target, values))
    if len({c[0] for c in comps}) != len(comps):
        raise FMUError(f"{path}: component names are not unique")
    return comps


def _connection_pairs(system: ET.Element, path: Path) -> list[tuple[str, str]]:
    """``("component.output", "component.input")`` of every connection, as in the SSD."""
    pairs = []
    for con in system.iter(_q("ssd:Connection")):
        ends = [con.get(a) for a in ("startElement", "startConnector", "endElement", "endConnector")]
        if not all(ends):
            raise FMUError(f"{path}: connections between system connectors are not supported: {ends}")
        pairs.append((f"{ends[0]}.{ends[1]}", f"{ends[2]}.{ends[3]}"))
    return pairs


def _experiment(root: ET.Element, step: float | None, path: Path) -> tuple[float, float, float]:
    """The communication step (``step``, else the annotations') and the default experiment's times."""
    exp = root.find(_q("ssd:DefaultExperiment"))
    t0 = float(exp.get("startTime", 0.0)) if exp is not None else 0.0
    t1 = float(exp.get("stopTime", math.nan)) if exp is not None else math.nan
    h = step if step is not None else _step_from_annotations(root)
    if h is None:
        raise InvalidArgumentError(f"{path} gives no communication step; pass step=")
    h = as_positive_scalar(h, "step")
    if math.isfinite(t1):
        check_step_fits(h, t0, t1)
    return h, t0, t1


def _diagram(
    blocks: dict[str, Any], pairs: list[tuple[str, str]], parameters: dict[str, dict[str, Any]], name: str, path: Path
) -> Any:
    """The blocks wired as the SSD connects them; unconnected inputs held at their parameter or start value."""
    import control as ct

    inputs_of = {n: set(b.input_labels) for n, b in blocks.items()}
    outputs_of = {n: set(b.output_labels) for n, b in blocks.items()}
    connected = set()
    conns = []
    for src, dst in pairs:
        (su, so), (du, di) = src.split(".", 1), dst.split(".", 1)
        if su not in blocks or so not in outputs_of[su]:
            raise FMUError(f"{path}: connection {src} -> {dst}: {src} is not an output of a component")
        if du not in blocks or di not in inputs_of[du]:
            raise FMUError(f"{path}: connection {src} -> {dst}: {dst} is not a real input of a component")
        conns.append([f"{du}.{di}", f"{su}.{so}"])
        connected.add((du, di))
    held = []
    for n, b in blocks.items():
        starts = {v.name: v.start for v in b.model_description.modelVariables}
        for i in b.input_labels:
            if (n, i) not in connected:
                value = parameters[n].get(i, starts.get(i))
                held.append((n, i, float(value) if value is not None else 0.0))
    systems = list(blocks.values())
    if held:
        consts = np.array([v for _, _, v in held])
        names = [f"{n}_{i}" for n, i, _ in held]
        systems.append(ct.nlsys(None, lambda t, x, u, p: consts, inputs=0, outputs=names, name="ssp_held_inputs"))
        conns += [[f"{n}.{i}", f"ssp_held_inputs.{n}_{i}"] for n, i, _ in held]
    outlist = [f"{n}.{o}" for n, b in blocks.items() for o in b.output_labels]
    outnames = [f"{n}_{o}" for n, b in blocks.items() for o in b.output_labels]
    return ct.interconnect(systems, connections=conns, inplist=[], outlist=outlist, outputs=outnames,
                           name=name, check_unused=False)
