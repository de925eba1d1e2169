"""Generate ``modelDescription.xml`` (FMI 2.0 and 3.0), ``buildDescription.xml`` and the
C configuration (``model_config.h``/``.c``) of a model from its :class:`~balsi.fmi.spec.ModelSpec`."""

from __future__ import annotations

import hashlib
import json
import uuid
from collections.abc import Sequence
from dataclasses import asdict
from xml.sax.saxutils import quoteattr

from ..core.errors import InvalidArgumentError
from ..core.version import __version__
from .spec import ModelSpec, VariableSpec

__all__ = [
    "generation_tool",
    "instantiation_token",
    "model_description",
    "build_description",
    "config_header",
    "config_source",
    "COMMON_SOURCES",
    "GLUE_SOURCE",
]

#: Shared C files compiled into every FMU (in ``fmus/common``).
COMMON_SOURCES = ("instance.c",)
#: The FMI function layer of each version (in ``fmus/common``).
GLUE_SOURCE = {"2.0": "fmi2_glue.c", "3.0": "fmi3_glue.c"}


def generation_tool() -> str:
    """The ``generationTool`` string: ``balsi <version>``.

    Examples
    --------
    >>> generation_tool().startswith("balsi ")
    True
    """
    return f"balsi {__version__}"


def _check_version(fmi_version: str) -> str:
    if fmi_version not in GLUE_SOURCE:
        raise InvalidArgumentError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    return fmi_version


def instantiation_token(spec: ModelSpec, extra: str = "") -> str:
    """A GUID derived from the specification and ``extra`` (for example the C sources).

    The same inputs give the same token, so builds are reproducible; any change in a
    variable, start value or source gives a new one.

    Examples
    --------
    >>> from balsi.fmi.build import sources_root
    >>> from balsi.fmi.spec import read_spec
    >>> tok = instantiation_token(read_spec(sources_root() / "models" / "TwoLinkArm"))
    >>> tok.startswith("{") and len(tok) == 38
    True
    """
    data = {k: v for k, v in asdict(spec).items() if k != "directory"}
    digest = hashlib.sha256((json.dumps(data, sort_keys=True, default=str) + extra).encode()).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=4)) + "}"


def _fmt(value: float | int | bool) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def _attrs(pairs: Sequence[tuple[str, object]]) -> str:
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in pairs if v is not None)


def _units(spec: ModelSpec, indent: str) -> list[str]:
    if not spec.units:
        return []
    lines = [f"{indent}<UnitDefinitions>"]
    for name, bases in sorted(spec.units.items()):
        base = _attrs([(b, _fmt(int(e) if float(e).is_integer() else e)) for b, e in sorted(bases.items())])
        lines.append(f"{indent}  <Unit name={quoteattr(name)}><BaseUnit{base}/></Unit>")
    lines.append(f"{indent}</UnitDefinitions>")
    return lines


def _experiment(spec: ModelSpec) -> str:
    e = spec.experiment
    if not e:
        return ""
    keys = [("startTime", "start"), ("stopTime", "stop"), ("tolerance", "tolerance"), ("stepSize", "step")]
    return "  <DefaultExperiment" + _attrs([(a, _fmt(e[k]) if k in e else None) for a, k in keys]) + "/>"


_LOG_CATEGORIES = [
    ("logEvents", "events: state, time and identifier events (with logging on)"),
    ("logStatusWarning", "warnings"),
    ("logStatusError", "errors: wrong calls, invalid parameters, failed steps"),
]


def _initial_unknowns(spec: ModelSpec) -> list[VariableSpec]:
    out = []
    state_like = {d.name for d in spec.derivatives} | {s.name for s in spec.states}
    for v in spec.variables:
        if v.causality == "output" and v.initial in ("approx", "calculated"):
            out.append(v)
        elif v.causality == "calculatedParameter":
            out.append(v)
        elif v.name in state_like and v.initial in ("approx", "calculated"):
            out.append(v)
    return out


def _dependencies(spec: ModelSpec, v: VariableSpec, ref: dict[str, int]) -> list[tuple[str, object]]:
    if v.depends is None:
        return []
    deps = sorted(v.depends.items(), key=lambda kv: ref[kv[0]])
    attrs: list[tuple[str, object]] = [("dependencies", " ".join(str(ref[n]) for n, _ in deps))]
    if deps:
        attrs.append(("dependenciesKind", " ".join(k for _, k in deps)))
    return attrs


def model_description(spec: ModelSpec, fmi_version: str, token: str, sources: list[str] | None = None) -> str:
    """The ``modelDescription.xml`` of ``spec`` for FMI ``"2.0"`` or ``"3.0"``.

    Parameters
    ----------
    spec : ModelSpec
        The model.
    fmi_version : {"2.0", "3.0"}
        The standard.
    token : str
        GUID (FMI 2.0) / instantiation token (FMI 3.0); must match the binary.
    sources : list of str, optional
        File names under ``sources/`` listed for FMI 2.0 (FMI 3.0 uses buildDescription.xml).

    Examples
    --------
    >>> from balsi.fmi.build import sources_root
    >>> from balsi.fmi.spec import read_spec
    >>> xml = model_description(read_spec(sources_root() / "models" / "TwoLinkArm"), "3.0", "{x}")
    >>> '<Float64 name="time" valueReference="0" causality="independent"' in xml
    True
    """
    _check_version(fmi_version)
    v2 = fmi_version == "2.0"
    cap = "FMUstate" if v2 else "FMUState"
    dd = "providesDirectionalDerivative" if v2 else "providesDirectionalDerivatives"
    common = [
        ("modelIdentifier", spec.name),
        (f"canGetAndSet{cap}", "true"),
        (f"canSerialize{cap}", "true"),
        (dd, "true" if spec.directional_derivatives else "false"),
    ]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>']
    head: list[tuple[str, object]] = [("fmiVersion", fmi_version), ("modelName", spec.name)]
    head.append(("guid" if v2 else "instantiationToken", token))
    head += [("description", spec.description), ("generationTool", generation_tool()),
             ("variableNamingConvention", "structured")]
    if v2:
        head.append(("numberOfEventIndicators", len(spec.event_indicators)))
    lines.append("<fmiModelDescription" + _attrs(head) + ">")
    src_xml = ""
    if v2 and sources:
        src_xml = "".join(f"<File name={quoteattr(s)}/>" for s in sources)
    if "me" in spec.interfaces:
        needs = spec.completed_integrator_step
        me = common + ([("completedIntegratorStepNotNeeded", "false" if needs else "true")] if v2
                       else [("needsCompletedIntegratorStep", "true" if needs else "false")])
        body = f"><SourceFiles>{src_xml}</SourceFiles></ModelExchange>" if src_xml else "/>"
        lines.append("  <ModelExchange" + _attrs(me) + body)
    if "cs" in spec.interfaces:
        cs = common + [("canHandleVariableCommunicationStepSize", "true")]
        if v2:
            cs += [("canInterpolateInputs", "false"), ("maxOutputDerivativeOrder", "0")]
        else:
            cs += [("hasEventMode", "false")]
        body = f"><SourceFiles>{src_xml}</SourceFiles></CoSimulation>" if src_xml else "/>"
        lines.append("  <CoSimulation" + _attrs(cs) + body)
    lines += _units(spec, "  ")
    lines.append("  <LogCategories>")
    for name, text in _LOG_CATEGORIES:
        lines.append(f"    <Category name={quoteattr(name)} description={quoteattr(text)}/>")
    lines.append("  </LogCategories>")
    exp = _experiment(spec)
    if exp:
        lines.append(exp)
    lines.append("  <ModelVariables>")
    index = {v.name: k + 1 for k, v in enumerate(spec.variables)}  # FMI 2.0 ScalarVariable indices
    vrs = {v.name: v.vr for v in spec.variables}
    ref = index if v2 else vrs
    if not v2:
        lines.append('    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"'
                     ' description="simulation time"/>')
    for v in spec.variables:
        base = [("name", v.name), ("valueReference", v.vr)]
        if v.description:
            base.append(("description", v.description))
        base += [("causality", v.causality), ("variability", v.variability)]
        if v.initial is not None:
            base.append(("initial", v.initial))
        typed: list[tuple[str, object]] = []
        if v.type == "Real":
            typed += [("unit", v.unit), ("min", _fmt(v.min) if v.min is not None else None),
                      ("max", _fmt(v.max) if v.max is not None else None)]
        elif v.type == "Integer":
            typed += [("min", int(v.min) if v.min is not None else None),
                      ("max", int(v.max) if v.max is not None else None)]
        if v.start is not None:
            typed.append(("start", _fmt(v.start)))
        if v.derivative_of is not None:
            typed.append(("derivative", ref[v.derivative_of]))
        if v2:
            lines.append(f"    <ScalarVariable{_attrs(base)}><{v.type}{_attrs(typed)}/></ScalarVariable>")
        else:
            tag = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}[v.type]
            lines.append(f"    <{tag}{_attrs(base + typed)}/>")
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    outputs = [v for v in spec.variables if v.causality == "output"]
    initial = _initial_unknowns(spec)
    if v2:
        for title, items, with_deps in (("Outputs", outputs, True), ("Derivatives", list(spec.derivatives), True),
                                        ("InitialUnknowns", initial, False)):
            if not items:
                continue
            lines.append(f"    <{title}>")
            for v in items:
                deps = _dependencies(spec, v, ref) if with_deps else []
                lines.append(f"      <Unknown{_attrs([('index', index[v.name])] + deps)}/>")
            lines.append(f"    </{title}>")
    else:
        for v in outputs:
            lines.append(f"    <Output{_attrs([('valueReference', v.vr)] + _dependencies(spec, v, ref))}/>")
        for v in spec.derivatives:
            attrs = _attrs([("valueReference", v.vr)] + _dependencies(spec, v, ref))
            lines.append(f"    <ContinuousStateDerivative{attrs}/>")
        for v in initial:
            lines.append(f"    <InitialUnknown valueReference=\"{v.vr}\"/>")
        for v in spec.event_indicators:
            lines.append(f"    <EventIndicator valueReference=\"{v.vr}\"/>")
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def build_description(spec: ModelSpec, sources: list[str]) -> str:
    """``sources/buildDescription.xml`` (FMI 3.0) listing the C files to compile.

    Examples
    --------
    >>> from balsi.fmi.build import sources_root
    >>> from balsi.fmi.spec import read_spec
    >>> "C99" in build_description(read_spec(sources_root() / "models" / "TwoLinkArm"), ["model.c"])
    True
    """
    files = "\n".join(f"      <SourceFile name={quoteattr(s)}/>" for s in sources)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
        f"  <BuildConfiguration modelIdentifier={quoteattr(spec.name)}>\n"
        '    <SourceFileSet language="C99">\n'
        f"{files}\n    </SourceFileSet>\n"
        '    <Library name="m"/>\n'
        "  </BuildConfiguration>\n</fmiBuildDescription>\n"
    )


_C_TYPE = {"Real": "TypeReal", "Integer": "TypeInteger", "Boolean": "TypeBoolean"}
_C_CAUSALITY = {
    "parameter": "CausalityParameter", "calculatedParameter": "CausalityCalculatedParameter",
    "input": "CausalityInput", "output": "CausalityOutput", "local": "CausalityLocal",
}
_C_VARIABILITY = {
    "constant": "VariabilityConstant", "fixed": "VariabilityFixed", "tunable": "VariabilityTunable",
    "discrete": "VariabilityDiscrete", "continuous": "VariabilityContinuous",
}
_C_INITIAL = {
    None: "InitialNone", "exact": "InitialExact", "approx": "InitialApprox", "calculated": "InitialCalculated",
}


def config_header(spec: ModelSpec, token: str) -> str:
    """``model_config.h``: identifier, token, counts, value references and ``ModelData``.

    Examples
    --------
    >>> from balsi.fmi.build import sources_root
    >>> from balsi.fmi.spec import read_spec
    >>> "#define N_STATES 4" in config_header(read_spec(sources_root() / "models" / "TwoLinkArm"), "{x}")
    True
    """
    lines = [
        f"/* Generated by {generation_tool()} from {spec.name}/model.toml: do not edit. */",
        "#ifndef MODEL_CONFIG_H",
        "#define MODEL_CONFIG_H",
        "",
        f'#define MODEL_IDENTIFIER_STRING "{spec.name}"',
        f'#define INSTANTIATION_TOKEN "{token}"',
        f"#define MODEL_HAS_ME {int('me' in spec.interfaces)}",
        f"#define MODEL_HAS_CS {int('cs' in spec.interfaces)}",
        f"#define MODEL_HAS_DIRECTIONAL_DERIVATIVES {int(spec.directional_derivatives)}",
        f"#define MODEL_HAS_CUSTOM_DO_STEP {int(spec.custom_do_step)}",
        f"#define MODEL_HAS_COMPLETED_STEP {int(spec.completed_integrator_step)}",
        f"#define MODEL_HAS_CS_STEP_END {int(spec.cs_step_end)}",
        f"#define N_VR {spec.n_vr}",
        f"#define N_STATES {len(spec.derivatives)}",
        f"#define N_EVENT_INDICATORS {len(spec.event_indicators)}",
        "",
        "enum {",
        "    vr_time = 0,",
    ]
    lines += [f"    {v.c_name} = {v.vr}," for v in spec.variables]
    lines.append("};")
    if any(v.name == "cs_step" for v in spec.variables):
        lines.append("#define CS_STEP_VR vr_cs_step")
    lines.append("")
    if spec.data_header:
        lines.append(f'#include "{spec.data_header}"')
    else:
        lines.append("typedef struct {\n    char unused;\n} ModelData;")
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def config_source(spec: ModelSpec) -> str:
    """``model_config.c``: the variable table and the state/indicator value references.

    Examples
    --------
    >>> from balsi.fmi.build import sources_root
    >>> from balsi.fmi.spec import read_spec
    >>> "STATE_VRS" in config_source(read_spec(sources_root() / "models" / "TwoLinkArm"))
    True
    """
    states = {s.name for s in spec.states}
    lines = [
        f"/* Generated by {generation_tool()} from {spec.name}/model.toml: do not edit. */",
        '#include "model.h"',
        "",
        "const VariableInfo MODEL_VARIABLES[N_VR] = {",
        '    [0] = {"time", TypeReal, CausalityIndependent, VariabilityContinuous, InitialNone, 0.0, VAR_DEFINED},',
    ]
    for v in spec.variables:
        flags = ["VAR_DEFINED"]
        if v.name in states:
            flags.append("VAR_STATE")
        if v.derivative_of is not None:
            flags.append("VAR_DERIVATIVE")
        if v.event_indicator:
            flags.append("VAR_EVENT_INDICATOR")
        start = 0.0 if v.start is None else float(v.start)
        name = v.name.replace("\\", "\\\\").replace('"', '\\"')
        lines.append(
            f'    [{v.vr}] = {{"{name}", {_C_TYPE[v.type]}, {_C_CAUSALITY[v.causality]}, '
            f"{_C_VARIABILITY[v.variability]}, {_C_INITIAL[v.initial]}, {start!r}, {' | '.join(flags)}}},"
        )
    lines.append("};")

    def table(name: str, items: list[str]) -> None:
        body = ", ".join(items) if items else "0"
        lines.append(f"const unsigned {name}[{max(len(items), 1)}] = {{{body}}};")

    table("STATE_VRS", [s.c_name for s in spec.states])
    table("DERIVATIVE_VRS", [d.c_name for d in spec.derivatives])
    table("EVENT_INDICATOR_VRS", [z.c_name for z in spec.event_indicators])
    lines.append("")
    return "\n".join(lines)
