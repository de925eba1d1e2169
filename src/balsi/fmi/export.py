"""Export the adaptive controller (CE controller + BaLSI identifier + triggers) as an FMU.

The FMU is compiled C: the controller's own sources (``fmus/models/BaLSIController``,
written once for any n joints and p parameters), the model's mathematics from
:func:`balsi.fmi.model_c.model_sources` (the same statement the Python and compiled paths
run), and a variable list generated for the configuration (:mod:`balsi.fmi.controller_spec`).
Nothing but the FMU is needed at run time, in any FMI 2.0 / 3.0 co-simulation host. The
configuration's values are the start values of its parameters (and of the reference
inputs), so the FMU runs the scenario as is; a host may still change any parameter before
initialisation.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..core.errors import FMUError, InvalidArgumentError
from .build import BuildResult, build_fmu, sources_root
from .controller_c import controller_equations
from .controller_config import ControllerConfig, config_from_case, two_link_config
from .controller_spec import controller_toml, layout_header, matrix_names, reference_parameters
from .model_c import model_sources

__all__ = ["export_controller", "controller_start_values", "start_values", "controller_config", "stage_controller",
           "CONTROLLER_MODEL"]

#: Name of the controller model (its C sources in ``fmus/models``, the FMU's model identifier).
CONTROLLER_MODEL = "BaLSIController"
#: The controller's own C files (the rest of its sources is generated per export).
_OWN_SOURCES = ("model.c", "moments.c", "update.c", "step.c", "linalg.c", "reference.c")


def start_values(cfg: ControllerConfig) -> dict[str, Any]:
    """The FMU's start values of a configuration: ``{variable name: value}``.

    Examples
    --------
    >>> from balsi.cases import paper_theta_hat0
    >>> sv = start_values(two_link_config(theta_hat0=paper_theta_hat0(), period=2.0, alpha=[1.0, 2.0]))
    >>> sv["T"], sv["alpha_22"], sv["estimate_b1"]
    (2.0, 2.0, False)
    """
    out: dict[str, Any] = {}
    for name, mat in (("alpha", cfg.alpha), ("beta", cfg.beta)):
        out.update({k: float(x) for k, x in zip(matrix_names(name, cfg.n_dof), mat.ravel())})
    for p, x in zip(cfg.parameter_names, cfg.theta_hat0):
        out[f"{p}_hat0"] = float(x)
        out[f"estimate_{p}"] = p in cfg.unknown
    out["period_enabled"] = cfg.period is not None
    if cfg.period is not None:
        out["T"] = float(cfg.period)
    out.update(trigger_enabled=cfg.trigger, position_weight=cfg.position_weight,
               velocity_weight=cfg.velocity_weight, margin_gain=cfg.margin, rank_tol=cfg.rank_tol,
               data_tol=cfg.data_tol, data_rtol=cfg.data_rtol, data_atol=cfg.data_atol,
               update_law=0 if cfg.gamma is None else 1, hold_compensation=cfg.hold_compensation,
               host_delay=cfg.host_delay, torque_source=cfg.torque_source)
    if cfg.gamma is not None:
        out["gamma"] = cfg.gamma
    for pattern, values in zip(("q{}_des", "qd{}_des", "qdd{}_des"), cfg.reference):
        out.update({pattern.format(i + 1): float(x) for i, x in enumerate(values)})
    out.update(reference_parameters(cfg))
    return out


def controller_start_values(**options: Any) -> dict[str, Any]:
    """The two-link controller's start values from keyword options (see :func:`two_link_config`).

    Raises
    ------
    InvalidArgumentError
        For a bad option.
    ParameterSetError
        If the initial estimate is outside ``parameter_set``.

    Examples
    --------
    >>> from balsi.cases import paper_theta_hat0
    >>> controller_start_values(theta_hat0=paper_theta_hat0())["estimate_a1"]
    True
    """
    return start_values(two_link_config(**options))


def controller_config(case: Any = None, **options: Any) -> ControllerConfig:
    """The configuration of a case or scenario, or (no case) of the two-link keyword options.

    Parameters
    ----------
    case : balsi.scenario.Case or Scenario, optional
        The closed loop (:func:`config_from_case`); None: the older two-link keywords.
    **options
        With a case: ``step``, ``hold_compensation``, ``host_delay``, ``torque_source``;
        without: :func:`two_link_config`'s keywords.

    Examples
    --------
    >>> import balsi
    >>> controller_config(balsi.load_scenario("paper")).unknown
    ('a1', 'a2', 'a3', 'a4')
    """
    if case is None:
        return two_link_config(**options)
    extra = set(options) - {"step", "hold_compensation", "host_delay", "torque_source", "reference_source"}
    if extra:
        raise InvalidArgumentError(f"export_controller: with a case, the options are step, hold_compensation, "
                                   f"host_delay, torque_source and reference_source (the rest is the scenario's); "
                                   f"got {sorted(extra)}")
    return config_from_case(case, **options)


def stage_controller(cfg: ControllerConfig, folder: str | os.PathLike[str],
                     sources: str | os.PathLike[str] | None = None) -> Path:
    """Write the controller's model folder for ``cfg`` (its C, the model's C, ``model.toml``) into ``folder``.

    Returns
    -------
    pathlib.Path
        The folder, ready for :func:`balsi.fmi.build_fmu`.

    Raises
    ------
    FMUError
        If the model has no C form, or a generated file clashes with the controller's own.
    """
    template = sources_root(sources) / "models" / CONTROLLER_MODEL
    dest = Path(folder)
    dest.mkdir(parents=True, exist_ok=True)
    own = [p for p in sorted(template.iterdir()) if p.suffix in (".c", ".h")]
    for path in own:
        shutil.copyfile(path, dest / path.name)
    generated = dict(model_sources(cfg.model))
    generated.update(controller_equations(cfg.n_dof, len(cfg.parameter_names)))
    generated["controller_layout.h"] = layout_header(cfg)
    clash = sorted(set(generated) & {p.name for p in own})
    if clash:
        raise FMUError(f"the model's C sources {clash} clash with the controller's own files")
    for name, text in generated.items():
        (dest / name).write_text(text, encoding="utf-8")
    c_files = [n for n in _OWN_SOURCES] + sorted(n for n in generated if n.endswith(".c"))
    (dest / "model.toml").write_text(controller_toml(cfg, c_files), encoding="utf-8")
    return dest


def export_controller(
    out_dir: str | os.PathLike[str],
    case: Any = None,
    *,
    fmi_versions: Iterable[str] = ("2.0", "3.0"),
    sources: str | os.PathLike[str] | None = None,
    compiler: str | None = None,
    backend: str = "gcc",
    cflags: Iterable[str] = (),
    windows: bool | None = None,
    **options: Any,
) -> list[BuildResult]:
    """Write the adaptive controller as a co-simulation FMU (``BaLSIController-fmi{2,3}.fmu``).

    Inputs ``q{i}``, ``qd{i}``, the reference ``q{i}_des, qd{i}_des, qdd{i}_des`` (start
    values: the reference at the start) and, optionally, ``tau{i}_applied``; outputs
    ``tau{i}``, the estimates ``{p}_hat``, ``V``, ``threshold``, ``n_updates``,
    ``last_update_time``, ``last_rank``, ``last_deferred``, ``last_kind``,
    ``torque_source_used``, ``loop_delay_steps``. The identifier samples its inputs at the
    communication points (``fmus/README.md`` says what a host must connect).

    Parameters
    ----------
    out_dir : path-like
        Output folder (created if missing).
    case : balsi.scenario.Case or Scenario, optional
        The closed loop to export (any model with a C form: the built-in models, any URDF
        robot); None: the paper's two-link controller from the older keyword ``options``.
    fmi_versions : iterable of str
        ``"2.0"`` and/or ``"3.0"``.
    sources, compiler, backend, cflags, windows
        As for :func:`balsi.fmi.build_fmu`.
    **options
        See :func:`controller_config`.

    Returns
    -------
    list of BuildResult

    Raises
    ------
    FMUError
        For a loop the FMU cannot express, or a model without a C form.
    InvalidArgumentError
        For a bad option (before anything is compiled).

    Examples
    --------
    >>> import tempfile, balsi
    >>> [r.path.name for r in export_controller(tempfile.mkdtemp(), balsi.load_scenario("paper"))]  # doctest: +SKIP
    ['BaLSIController-fmi2.fmu', 'BaLSIController-fmi3.fmu']
    """
    cfg = controller_config(case, **options)
    versions = list(fmi_versions)
    if not versions:
        raise InvalidArgumentError("fmi_versions: expected at least one of '2.0', '3.0', got none")
    with tempfile.TemporaryDirectory(prefix="balsi-controller-") as tmp:
        folder = stage_controller(cfg, Path(tmp) / CONTROLLER_MODEL, sources)
        return [build_fmu(folder, out_dir, v, sources=sources, compiler=compiler, backend=backend,
                          cflags=tuple(cflags), windows=windows) for v in versions]
