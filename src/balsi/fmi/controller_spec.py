"""The controller FMU's variables for one configuration: ``model.toml`` and ``controller_layout.h``.

The controller's C (``fmus/models/BaLSIController``) is written once for any number of
joints n and parameters p; what changes per export is the variable list. It is generated
here, group by group (q, qd, the reference, the estimates, the gains, ...), so each group
has consecutive value references and the C indexes it from its first one (the ``VR_*``
macros of ``controller_layout.h``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .controller_config import ControllerConfig
from .controller_reference import REFERENCE_KINDS

__all__ = ["controller_toml", "layout_header", "TORQUE_SOURCES", "matrix_names", "reference_parameters"]

#: Values of the ``torque_source`` parameter (-1: chosen from the data at each update).
TORQUE_SOURCES = ("applied", "held", "after", "held-late", "after-late")
#: balsi's unit spellings → FMI unit names and their base-unit exponents.
_UNITS = {
    "rad": ("rad", {"rad": 1}),
    "m": ("m", {"m": 1}),
    "kg": ("kg", {"kg": 1}),
    "kg*m": ("kg.m", {"kg": 1, "m": 1}),
    "kg*m^2": ("kg.m2", {"kg": 1, "m": 2}),
    "N*m": ("N.m", {"kg": 1, "m": 2, "s": -2}),
    "N": ("N", {"kg": 1, "m": 1, "s": -2}),
    "s": ("s", {"s": 1}),
}


#: The generator's per-joint parameter groups: (name pattern, ReferenceGenerator field, what, unit kind).
_REFERENCE_GROUPS = (
    ("ref_amplitude{}", "amplitude", "sinusoid amplitude of joint {}", "joint"),
    ("ref_frequency{}", "frequency", "sinusoid frequency of joint {}", "rad/s"),
    ("ref_phase{}", "phase", "sinusoid phase of joint {}", "rad"),
    ("ref_offset{}", "offset", "sinusoid offset (set-point) of joint {}", "joint"),
    ("ref_q_start{}", "q_start", "minimum-jerk move: start of joint {}", "joint"),
    ("ref_q_end{}", "q_end", "minimum-jerk move: end of joint {}", "joint"),
)


def reference_parameters(cfg: ControllerConfig) -> dict[str, Any]:
    """The generator's parameters and their start values (``reference_source``, ``ref_*``).

    Examples
    --------
    >>> from balsi.fmi.controller_config import two_link_config
    >>> from balsi.cases import paper_theta_hat0
    >>> sv = reference_parameters(two_link_config(theta_hat0=paper_theta_hat0()))
    >>> sv["reference_source"], sv["reference_kind"], sv["ref_offset1"]
    (0, 0, -1.5707963267948966)
    """
    g, n = cfg.generator, cfg.n_dof
    per = g.per_joint(n)
    out: dict[str, Any] = {"reference_source": int(g.source), "reference_kind": REFERENCE_KINDS[g.kind]}
    for pattern, key, _, _ in _REFERENCE_GROUPS:
        out.update({pattern.format(i + 1): float(per[key][i]) for i in range(n)})
    out.update(ref_duration=float(g.duration), ref_t_start=float(g.t_start))
    return out


def _reference_parameters(cfg: ControllerConfig) -> list[str]:
    values = reference_parameters(cfg)
    units: dict[str, list[str | None]] = {"joint": cfg.joint_units, "rad/s": ["rad/s"] * cfg.n_dof,
                                          "rad": ["rad"] * cfg.n_dof}
    out = [
        _param("reference_source", values["reference_source"], "where the law and V read the reference: 0 the "
               "inputs q_des, qd_des, qdd_des, 1 the FMU's generator (reference_kind and the ref_* parameters)",
               type_="Integer"),
        _param("reference_kind", values["reference_kind"], "the generator: -1 none (the inputs only), 0 the "
               "set-point ref_offset, 1 the sinusoid ref_offset + ref_amplitude sin(ref_frequency t + ref_phase), "
               "2 the minimum-jerk move from ref_q_start to ref_q_end", type_="Integer"),
    ]
    for pattern, _, what, unit in _REFERENCE_GROUPS:
        for i in range(cfg.n_dof):
            out.append(_param(pattern.format(i + 1), values[pattern.format(i + 1)], what.format(i + 1),
                              unit=units[unit][i]))
    out.append(_param("ref_duration", values["ref_duration"], "minimum-jerk move: its length (> 0)", unit="s"))
    out.append(_param("ref_t_start", values["ref_t_start"], "minimum-jerk move: its start time", unit="s"))
    return out


def matrix_names(prefix: str, n: int) -> list[str]:
    """``{prefix}_{i}{j}`` row by row (``{prefix}_{i}_{j}`` from 10 joints on).

    Examples
    --------
    >>> matrix_names("alpha", 2)
    ['alpha_11', 'alpha_12', 'alpha_21', 'alpha_22']
    """
    sep = "" if n < 10 else "_"
    return [f"{prefix}_{i + 1}{sep}{j + 1}" for i in range(n) for j in range(n)]


def _toml_value(x: Any) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "true" if x else "false"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return repr(float(x))


def _var(name: str, causality: str, variability: str, description: str, *, start: Any = None, type_: str = "Real",
         unit: str | None = None, depends: str | None = None, initial: str | None = None) -> str:
    lines = ["[[variable]]", f'name = "{name}"']
    if type_ != "Real":
        lines.append(f'type = "{type_}"')
    lines += [f'causality = "{causality}"', f'variability = "{variability}"']
    if initial is not None:
        lines.append(f'initial = "{initial}"')
    if start is not None:
        lines.append(f"start = {_toml_value(start)}")
    if unit is not None:
        lines.append(f'unit = "{unit}"')
    lines.append(f'description = "{description}"')
    if depends is not None:
        lines.append(f"depends = {depends}")
    return "\n".join(lines)


def _unit(spelling: str | None) -> str | None:
    return None if spelling is None or spelling not in _UNITS else _UNITS[spelling][0]


def _output(name: str, description: str, *, type_: str = "Real", unit: str | None = None,
            variability: str = "discrete", depends: str = "{}") -> str:
    return _var(name, "output", variability, description, type_=type_, unit=unit, initial="calculated",
                depends=depends)


def _param(name: str, start: Any, description: str, *, type_: str = "Real", unit: str | None = None) -> str:
    return _var(name, "parameter", "fixed", description, start=start, type_=type_, unit=unit)


def _inputs(cfg: ControllerConfig) -> list[str]:
    n = cfg.n_dof
    out = []
    groups = (("q{}", "measured joint {} position", cfg.joint_units, None),
              ("qd{}", "measured joint {} rate", cfg.rate_units, None),
              ("q{}_des", "reference joint {} position", cfg.joint_units, cfg.reference[0]),
              ("qd{}_des", "reference joint {} rate", cfg.rate_units, cfg.reference[1]),
              ("qdd{}_des", "reference joint {} acceleration", cfg.acceleration_units, cfg.reference[2]))
    for pattern, what, units, start in groups:
        for i in range(n):
            value = 0.0 if start is None else float(start[i])
            out.append(_var(pattern.format(i + 1), "input", "continuous", what.format(i + 1), start=value,
                            unit=units[i]))
    for i in range(n):
        out.append(_var(f"tau{i + 1}_applied", "input", "continuous",
                        f"joint {i + 1} force the plant applied over the step that ended at this communication point "
                        f"(optional: connect the plant's tau{i + 1}_applied if it has one)", start=0.0,
                        unit=cfg.force_units[i]))
    return out


def _outputs(cfg: ControllerConfig) -> list[str]:
    n = cfg.n_dof
    known = [f"q{i}" for i in range(1, n + 1)] + [f"qd{i}" for i in range(1, n + 1)]
    ref = [f"q{i}_des" for i in range(1, n + 1)] + [f"qd{i}_des" for i in range(1, n + 1)]
    tau_dep = "{ " + ", ".join(f'{k} = "dependent"' for k in known + ref
                               + [f"qdd{i}_des" for i in range(1, n + 1)]) + " }"
    v_dep = "{ " + ", ".join(f'{k} = "dependent"' for k in known + ref) + " }"
    out = [_output(f"tau{i + 1}", f"joint {i + 1} force of the certainty-equivalence law at the current estimate",
                   unit=cfg.force_units[i], variability="continuous", depends=tau_dep) for i in range(n)]
    out += [_output(f"{p}_hat", f"estimate of {p}", unit=_unit(cfg.parameter_units.get(p)))
            for p in cfg.parameter_names]
    out.append(_output("V", "trigger Lyapunov function V = (w_p |e1|^2 + w_v |e2|^2) / 2", variability="continuous",
                       depends=v_dep))
    out.append(_output("threshold", "trigger threshold max(V(tau_i) + a(e(tau_i)), floor); the trigger fires when "
                                    "V reaches it"))
    counters = (
        ("n_updates", "number of identifier events so far"),
        ("last_rank", "directions of G the last update used"),
        ("last_deferred", "directions of G the last update left for later data (below the data's resolution)"),
        ("last_kind", "kind of the last event: 0 none, 1 regulation trigger, 2 period T"),
        ("torque_source_used", "the applied-torque hypothesis in use: 0 the inputs tau_applied, 1 own output held "
                               "(before the event), 2 own output after the event, 3 and 4 the same one step late"),
        ("loop_delay_steps", "communication steps between a sample and the step the plant holds its torque over "
                             "(0 Gauss-Seidel, 1 Jacobi), told by host_delay or found from the data"),
    )
    groups = (("q{}_ref", "joint {} position", cfg.joint_units), ("qd{}_ref", "joint {} rate", cfg.rate_units),
              ("qdd{}_ref", "joint {} acceleration", cfg.acceleration_units))
    ref_dep = "{ " + ", ".join(f'{k} = "dependent"' for k in ref + [f"qdd{i}_des" for i in range(1, n + 1)]) + " }"
    for pattern, what, units in groups:
        out += [_output(pattern.format(i + 1), f"reference {what.format(i + 1)} at the latest sample, as the law and "
                        "V use it (the inputs or the generator)", unit=units[i], variability="continuous",
                        depends=ref_dep) for i in range(n)]
    out.append(_output("last_update_time", "time tau_i of the last identifier event", unit="s"))
    out += [_output(name, text, type_="Integer") for name, text in counters]
    return out


def _parameters(cfg: ControllerConfig) -> list[str]:
    out = []
    for name, mat in (("alpha", cfg.alpha), ("beta", cfg.beta)):
        for label, x in zip(matrix_names(name, cfg.n_dof), mat.ravel()):
            out.append(_param(label, float(x), f"entry of the gain {name} (its symmetric part must be positive "
                                               "definite)", unit="1/s"))
    for p, x in zip(cfg.parameter_names, cfg.theta_hat0):
        out.append(_param(f"{p}_hat0", float(x), f"initial estimate of {p} (used throughout when it is known)",
                          unit=_unit(cfg.parameter_units.get(p))))
    for p in cfg.parameter_names:
        out.append(_param(f"estimate_{p}", p in cfg.unknown, f"whether {p} is estimated", type_="Boolean"))
    out += [
        _param("T", cfg.period if cfg.period is not None else 5.0, "period of the periodic update", unit="s"),
        _param("period_enabled", cfg.period is not None, "whether the periodic update is on", type_="Boolean"),
        _param("trigger_enabled", cfg.trigger, "whether the regulation trigger is on", type_="Boolean"),
        _param("position_weight", cfg.position_weight, "w_p of the trigger's V"),
        _param("velocity_weight", cfg.velocity_weight, "w_v of the trigger's V"),
        _param("margin_gain", cfg.margin, "c of the trigger margin a(e) = c |e|^2"),
        _param("rank_tol", cfg.rank_tol, "eigenvalues of G below rank_tol times the largest count as zero"),
        _param("data_tol", cfg.data_tol, "also keep the estimate when |Z - G th| <= data_tol (|G| |th| + |Z|)"),
        _param("data_rtol", cfg.data_rtol, "relative accuracy of the sampled signals (the resolution of the data)"),
        _param("data_atol", cfg.data_atol, "absolute accuracy of the sampled signals"),
        _param("update_law", 0 if cfg.gamma is None else 1, "0 the exact update (21), 1 the relaxed one (23)",
               type_="Integer"),
        _param("gamma", _default_gamma() if cfg.gamma is None else cfg.gamma,
               "the relaxed update's trust in the data, relative to the size of theta (RelaxedUpdate.gamma)"),
        _param("hold_compensation", cfg.hold_compensation, "evaluate the law at the state predicted to the middle "
               "of the step the plant holds it over", type_="Boolean"),
        _param("host_delay", cfg.host_delay, "the host's loop delay in steps: 0 (Gauss-Seidel), 1 (Jacobi), "
               "-1 found from tau_applied or the data", type_="Integer"),
        _param("torque_source", cfg.torque_source, "the applied-torque hypothesis: -1 the one the data support "
               "(default), 0 the inputs tau_applied, 1 .. 4 own outputs (see torque_source_used)", type_="Integer"),
    ]
    return out + _reference_parameters(cfg)


def controller_toml(cfg: ControllerConfig, sources: Sequence[str]) -> str:
    """The ``model.toml`` of the controller FMU for ``cfg``, compiling ``sources``.

    Parameters
    ----------
    cfg : ControllerConfig
        The configuration (its values become start values).
    sources : sequence of str
        The C files of the model (the controller's own and the model's).

    Examples
    --------
    >>> from balsi.fmi.controller_config import two_link_config
    >>> from balsi.cases import paper_theta_hat0
    >>> text = controller_toml(two_link_config(theta_hat0=paper_theta_hat0()), ["model.c"])
    >>> 'name = "b2s_hat0"' in text, 'name = "alpha_22"' in text
    (True, True)
    """
    units = {u for u in cfg.joint_units + cfg.rate_units + cfg.acceleration_units + cfg.force_units if u}
    units |= {u for u in map(_unit, cfg.parameter_units.values()) if u is not None} | {"s", "1/s", "rad", "rad/s"}
    table = {v[0]: v[1] for v in _UNITS.values()} | {
        "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2}, "m/s": {"m": 1, "s": -1},
        "m/s2": {"m": 1, "s": -2}, "1/s": {"s": -1}}
    unit_lines = [f'"{u}" = {{ ' + ", ".join(f"{k} = {e}" for k, e in table[u].items()) + " }" for u in sorted(units)]
    head = [
        "# Generated by balsi.fmi.export for one configuration: do not edit.",
        "[model]",
        'name = "BaLSIController"',
        f'description = "Regulation-triggered adaptive controller for {cfg.model_label} ({cfg.n_dof} joints, '
        f'{len(cfg.parameter_names)} parameters): certainty-equivalence backstepping with a batch least-squares '
        'identifier (BaLSI), sampled at the communication points"',
        'interfaces = ["cs"]',
        "custom_do_step = true",
        'data_header = "model_data.h"',
        "sources = [" + ", ".join(f'"{s}"' for s in sources) + "]",
        "", "[experiment]", "start = 0.0", f"stop = {cfg.horizon!r}", f"step = {cfg.step!r}", "", "[units]",
        *unit_lines, "",
    ]
    return "\n".join(head) + "\n" + "\n\n".join(_inputs(cfg) + _outputs(cfg) + _parameters(cfg)) + "\n"


def layout_header(cfg: ControllerConfig) -> str:
    """``controller_layout.h``: the sizes and the first value reference of each group.

    Examples
    --------
    >>> from balsi.fmi.controller_config import two_link_config
    >>> from balsi.cases import paper_theta_hat0
    >>> "#define CTRL_N_THETA 7" in layout_header(two_link_config(theta_hat0=paper_theta_hat0()))
    True
    """
    first = {
        "VR_Q": "q1", "VR_QD": "qd1", "VR_Q_DES": "q1_des", "VR_QD_DES": "qd1_des", "VR_QDD_DES": "qdd1_des",
        "VR_TAU_APPLIED": "tau1_applied", "VR_TAU": "tau1",
        "VR_THETA_HAT": f"{cfg.parameter_names[0]}_hat", "VR_THETA_HAT0": f"{cfg.parameter_names[0]}_hat0",
        "VR_ESTIMATE": f"estimate_{cfg.parameter_names[0]}",
        "VR_ALPHA": matrix_names("alpha", cfg.n_dof)[0], "VR_BETA": matrix_names("beta", cfg.n_dof)[0],
        "VR_Q_REF": "q1_ref", "VR_QD_REF": "qd1_ref", "VR_QDD_REF": "qdd1_ref",
    } | {f"VR_{pattern.split('{')[0].upper()}": pattern.format(1) for pattern, *_ in _REFERENCE_GROUPS}
    from .spec import VariableSpec

    def c_name(name: str) -> str:
        return VariableSpec(name, 0, "Real", "local", "fixed", None, None).c_name

    lines = ["/* Generated by balsi.fmi.export with the variable list: do not edit. */",
             "#ifndef BALSI_CONTROLLER_LAYOUT_H", "#define BALSI_CONTROLLER_LAYOUT_H", "",
             f"#define CTRL_N_DOF {cfg.n_dof}", f"#define CTRL_N_THETA {len(cfg.parameter_names)}", ""]
    lines += [f"#define {macro} {c_name(name)}" for macro, name in first.items()]
    return "\n".join(lines + ["", *_identifier_constants(), "", "#endif", ""])


def _default_gamma() -> float:
    from ..identify.update import RelaxedUpdate

    return float(RelaxedUpdate.gamma)


def _identifier_constants() -> list[str]:
    """The update rule's constants, written from their Python home so that the C follows it."""
    from ..identify.resolution import Resolution
    from ..identify.update import DECISION_MARGIN, MAX_TRUST, RelaxedUpdate

    values = {"RESOLUTION_SAFETY": Resolution.safety, "DECISION_MARGIN": DECISION_MARGIN,
              "MAX_TRUST": MAX_TRUST, "DEFAULT_GAMMA": RelaxedUpdate.gamma}
    return ["/* balsi.identify's update rule: Resolution.safety, DECISION_MARGIN, MAX_TRUST, RelaxedUpdate.gamma */",
            *(f"#define {name} {float(value)!r}" for name, value in values.items())]
