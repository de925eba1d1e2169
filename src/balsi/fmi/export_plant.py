"""Export a model's plant as an FMU: any robot balsi can write in C, FMI 2.0 and 3.0, ME and CS.

One C plant (``fmus/models/EulerLagrangePlant/model.c``) serves every model: its mathematics
comes from :func:`balsi.fmi.model_c.model_sources` (a built-in model's equations, or the C
rigid-body engine driven by a robot's constant table), and the variables of each export are
generated here as a ``model.toml`` that :func:`balsi.fmi.build_fmu` builds like any other:

- inputs ``tau{i}`` (N·m, or N for a prismatic joint), start 0;
- continuous states and outputs ``q{i}``, ``qd{i}``, start values the initial state;
- parameters: the base parameters θ (``model.parameter_names``), start values their true
  values; the FMU checks at initialisation that they are finite and give a positive
  definite M(q) at the initial q;
- discrete outputs ``tau{i}_applied``: the torque held over the last communication step
  (co-simulation; Model Exchange: the torque at the last event), as the two-link arm FMU.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..core.checks import as_vector
from ..core.errors import FMUError, InvalidArgumentError
from ..models.euler_lagrange import EulerLagrangeModel
from .build import BuildResult, build_fmu, sources_root
from .model_c import model_sources

__all__ = ["export_plant", "plant_name", "PLANT_SOURCE"]

#: The generic plant's C file (under ``fmus/models``).
PLANT_SOURCE = "EulerLagrangePlant/model.c"
_HEADER = "balsi_plant.h"
_UNITS = {
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2},
    "kg": {"kg": 1}, "kg.m": {"kg": 1, "m": 1}, "kg.m2": {"kg": 1, "m": 2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "N.s/m": {"kg": 1, "s": -1},
}
#: The spellings of a model's ``parameter_units`` → FMI unit names (the friction terms' too)
_THETA_UNITS = {"kg": "kg", "kg*m": "kg.m", "kg*m^2": "kg.m2", "N*m*s/rad": "N.m.s/rad", "N*s/m": "N.s/m",
                "N*m": "N.m", "N": "N"}


def plant_name(source: Any) -> str:
    """The default FMU name of a plant: a name (a scenario's) or a model's, in CamelCase, then ``Plant``.

    Parameters
    ----------
    source : str or EulerLagrangeModel
        A name, or a model (a robot's URDF name, else the model's class name).

    Examples
    --------
    >>> from balsi.models import Pendulum, robots
    >>> plant_name(Pendulum()), plant_name(robots.load_robot("ur5_like")), plant_name("ur5-payload")
    ('PendulumPlant', 'Ur5LikePlant', 'Ur5PayloadPlant')
    """
    if isinstance(source, str):
        base = source
    else:
        robot = getattr(source, "pinocchio_model", None) if hasattr(type(source), "pinocchio_model") else None
        base = str(robot.name) if robot is not None and str(robot.name) else type(source).__name__
    parts = [p for p in re.split(r"[^A-Za-z0-9]+", base) if p]
    name = "".join(p[0].upper() + p[1:] for p in parts) or "Model"
    if name[0].isdigit():
        name = "M" + name
    return name if name.endswith("Plant") else name + "Plant"


def _state(value: Any, what: str, n: int) -> list[float]:
    x = np.zeros(n) if value is None else as_vector(value, what, n)
    if not np.all(np.isfinite(x)):
        raise InvalidArgumentError(f"{what}: expected {n} finite numbers, got {np.asarray(x).tolist()}")
    return [float(v) for v in x]


def _variable(**fields: Any) -> str:
    lines = ["[[variable]]"]
    for key, value in fields.items():
        if isinstance(value, dict):
            inner = ", ".join(f"{json.dumps(k)} = {json.dumps(v)}" for k, v in value.items())
            lines.append(f"{key} = {{ {inner} }}")
        else:
            lines.append(f"{key} = {json.dumps(value)}")
    return "\n".join(lines)


def _names(model: EulerLagrangeModel) -> dict[str, list[str]]:
    sig = model.signals
    names = {"tau": list(sig["tau"]), "q": list(sig["q"]), "qd": list(sig["qd"]),
             "applied": [f"{t}_applied" for t in sig["tau"]], "theta": list(model.parameter_names)}
    taken = [n for group in names.values() for n in group] + ["cs_step", "time"]
    clash = sorted({n for n in taken if taken.count(n) > 1})
    if clash:
        raise FMUError(f"model {type(model).__name__}: the plant's variable names {clash} are not unique "
                       "(a base parameter named like a signal)")
    return names


def _toml(model: EulerLagrangeModel, name: str, q0: Sequence[float], qd0: Sequence[float],
          cs_step: float | None, files: Sequence[str]) -> str:
    """The generated ``model.toml`` of one export."""
    n, names = model.n_dof, _names(model)
    prismatic = model.prismatic_joints
    units = getattr(model, "parameter_units", {})
    head = [
        "# Generated by balsi.fmi.export_plant: the plant of one model (do not edit; export again).",
        "[model]", f"name = {json.dumps(name)}",
        f"description = {json.dumps(f'{model!r} as a plant: M(q) qdd + C(q, qd) qd + G(q) = tau (balsi)')}",
        'interfaces = ["me", "cs"]', "cs_step_end = true", *([f"cs_step = {cs_step!r}"] if cs_step else []),
        f"sources = {json.dumps(list(files))}", "",
        "[experiment]", "start = 0.0", "stop = 10.0", "step = 0.01", "tolerance = 1e-8", "", "[units]",
        *[f"{json.dumps(u)} = {{ {', '.join(f'{b} = {e}' for b, e in bases.items())} }}"
          for u, bases in _UNITS.items()], "",
    ]
    out: list[str] = []
    everything = {v: "dependent" for v in names["q"] + names["qd"] + names["tau"]}
    for i in range(n):
        lin = prismatic[i]
        out.append(_variable(name=names["tau"][i], causality="input", variability="continuous", start=0.0,
                             unit="N" if lin else "N.m", description=f"joint {i + 1} {'force' if lin else 'torque'}"))
    for group, values, unit in (("q", q0, ("m", "rad")), ("qd", qd0, ("m/s", "rad/s"))):
        for i in range(n):
            v = names[group][i]
            out.append(_variable(name=v, causality="output", variability="continuous", initial="exact",
                                 start=values[i], unit=unit[0] if prismatic[i] else unit[1], state=True,
                                 description=f"joint {i + 1} {'position' if group == 'q' else 'rate'}",
                                 depends={v: "constant"}))
    for i in range(n):
        out.append(_variable(name=f"der({names['q'][i]})", derivative_of=names["q"][i],
                             unit="m/s" if prismatic[i] else "rad/s", depends={names["qd"][i]: "constant"}))
    for i in range(n):
        out.append(_variable(name=f"der({names['qd'][i]})", derivative_of=names["qd"][i],
                             unit="m/s2" if prismatic[i] else "rad/s2", depends=everything))
    for k, (p, value) in enumerate(zip(names["theta"], model.base_parameters(), strict=True)):
        fields: dict[str, Any] = {"name": p, "causality": "parameter", "variability": "fixed",
                                  "start": float(value), "description": f"base parameter {k + 1}"}
        if units.get(p) in _THETA_UNITS:
            fields["unit"] = _THETA_UNITS[units[p]]
        out.append(_variable(**fields))
    for i in range(n):
        out.append(_variable(name=names["applied"][i], causality="output", variability="discrete",
                             initial="calculated", unit="N" if prismatic[i] else "N.m", depends={},
                             description=f"joint {i + 1} input held over the last communication step "
                             "(model exchange: at the last event)"))
    return "\n".join(head) + "\n" + "\n\n".join(out) + "\n"


def _plant_header(model: EulerLagrangeModel) -> str:
    names = _names(model)

    def table(vs: Sequence[str]) -> str:
        return "{" + ", ".join("vr_" + re.sub(r"[^A-Za-z0-9_]", "_", v).strip("_").replace("__", "_")
                               for v in vs) + "}"

    rows = [("TAU", names["tau"]), ("Q", names["q"]), ("QD", names["qd"]),
            ("DER_Q", [f"der({v})" for v in names["q"]]), ("DER_QD", [f"der({v})" for v in names["qd"]]),
            ("THETA", names["theta"]), ("APPLIED", names["applied"])]
    lines = ["/* Generated by balsi.fmi.export_plant: the value references of the plant's variables. */",
             "#ifndef BALSI_PLANT_H", "#define BALSI_PLANT_H", ""]
    lines += [f"#define PLANT_VR_{key} {table(vs)}" for key, vs in rows]
    return "\n".join(lines + ["", "#endif /* BALSI_PLANT_H */", ""])


def export_plant(
    model: EulerLagrangeModel,
    out_dir: str | os.PathLike[str],
    *,
    q0: Any = None,
    qd0: Any = None,
    name: str | None = None,
    fmi_versions: Iterable[str] = ("2.0", "3.0"),
    cs_step: float | None = None,
    sources: str | os.PathLike[str] | None = None,
    compiler: str | None = None,
    backend: str = "gcc",
    windows: bool | None = None,
    cflags: Sequence[str] = (),
) -> list[BuildResult]:
    """Write a model's plant as FMUs ``<name>-fmi2.fmu`` / ``-fmi3.fmu`` (Model Exchange and Co-Simulation).

    Parameters
    ----------
    model : DescribedModel or RigidBodyModel
        The plant: :class:`~balsi.models.TwoLinkArm`, :class:`~balsi.models.Pendulum`, or any
        robot (:class:`~balsi.models.RigidBodyModel`, payloads included); its true base
        parameters become the FMU's parameters.
    out_dir : path-like
        Output folder (created if missing).
    q0, qd0 : array_like, optional
        Start values of the joint positions and rates (default zeros).
    name : str, optional
        The FMU's model name, a C identifier (default :func:`plant_name`).
    fmi_versions : iterable of str
        ``"2.0"`` and/or ``"3.0"``.
    cs_step : float, optional
        Largest step of the co-simulation interface's internal RK4 integrator [s] (the
        start value of the FMU parameter ``cs_step``; default that of every balsi FMU,
        :func:`balsi.fmi.spec.read_spec`).
    sources, compiler, backend, windows, cflags
        As for :func:`balsi.fmi.build_fmu`.

    Returns
    -------
    list of BuildResult

    Raises
    ------
    FMUError
        For a model with no C form (see :func:`balsi.fmi.model_c.model_sources`), or a failed build.
    InvalidArgumentError
        For a bad start value, name or step.

    Examples
    --------
    >>> import tempfile
    >>> from balsi.models import Pendulum
    >>> [r.path.name for r in export_plant(Pendulum(), tempfile.mkdtemp(), q0=[0.3])]  # doctest: +SKIP
    ['PendulumPlant-fmi2.fmu', 'PendulumPlant-fmi3.fmu']
    """
    if not isinstance(model, EulerLagrangeModel):
        raise InvalidArgumentError(f"model: expected an EulerLagrangeModel, got {type(model).__name__}")
    name = plant_name(model) if name is None else name
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise InvalidArgumentError(f"name: expected a C identifier, got {name!r}")
    if cs_step is not None and not (isinstance(cs_step, (int, float)) and math.isfinite(cs_step) and cs_step > 0):
        raise InvalidArgumentError(f"cs_step: expected a positive step in seconds, got {cs_step!r}")
    versions = list(fmi_versions)
    if not versions:
        raise InvalidArgumentError("fmi_versions: expected at least one of '2.0', '3.0', got none")
    n = model.n_dof
    start_q, start_qd = _state(q0, "q0", n), _state(qd0, "qd0", n)
    files = model_sources(model)
    plant_c = (sources_root(sources) / "models" / PLANT_SOURCE).read_text(encoding="utf-8")
    c_files = ["model.c"] + sorted(f for f in files if f.endswith(".c"))
    step = None if cs_step is None else float(cs_step)
    generated = {**files, "model.c": plant_c, _HEADER: _plant_header(model),
                 "model.toml": _toml(model, name, start_q, start_qd, step, c_files)}
    with tempfile.TemporaryDirectory(prefix="balsi-plant-") as tmp:
        folder = Path(tmp) / name
        folder.mkdir()
        for fname, text in generated.items():
            (folder / fname).write_text(text, encoding="utf-8")
        return [build_fmu(folder, out_dir, v, sources=sources, compiler=compiler, backend=backend, windows=windows,
                          cflags=cflags) for v in versions]
