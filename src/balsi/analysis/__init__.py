"""Analysis: linearisation, stability maps, gain tuning, baselines and sweeps.

- :mod:`~balsi.analysis.linearise` — the flow between events with held states as
  parameters; python-control's ``find_operating_point`` and ``linearize`` on it;
- :mod:`~balsi.analysis.stability` — where the non-adaptive loop is stable over
  scalings of θ̂;
- :mod:`~balsi.analysis.tuning` — maps over (α, β) and (T, c), Pareto front, a
  recommended setting;
- :mod:`~balsi.analysis.baselines` — BaLSI against Slotine–Li and fixed CE;
- :mod:`~balsi.analysis.sweep` with :mod:`~balsi.analysis.design`,
  :mod:`~balsi.analysis.study`, :mod:`~balsi.analysis.executors`,
  :mod:`~balsi.analysis.table` — Monte Carlo and grid studies over dotted keys of a
  scenario, local or on Dask, resumable (measurement noise, a scenario setting, is
  :mod:`balsi.models.noise`).

Everything here works on a :class:`~balsi.scenario.Scenario` and the
:class:`~balsi.scenario.Case` it builds; nothing names a particular model.
"""

from .baselines import CONTROLLERS, Comparison, SlotineLiGains, compare, slotine_li_case
from .design import Distribution, RunSpec, SweepDesign, parse_distribution
from .executors import (
    DaskExecutor,
    Executor,
    LocalExecutor,
    SerialExecutor,
    resolve_executor,
)
from .linearise import (
    FrozenLoop,
    Linearisation,
    backstepping_error_matrix,
    damping_ratio,
    eigenvalue_distance,
    freeze_held_states,
    linearise,
    linearise_at_set_point,
    linearise_loop,
    set_estimate,
    spectral_abscissa,
)
from .metrics import (
    ResponseMetrics,
    parameter_error_trace,
    peak_torque_trace,
    response_metrics,
    settling_time,
    true_errors,
)
from .progress import Progress
from .stability import StabilityMap, set_point_state, stability_map
from .study import ScenarioTask, row_columns
from .sweep import (
    SweepResult,
    evaluate,
    failure_report,
    load_table,
    run_sweep,
    summarise,
)
from .table import CorruptTableError, RunTable
from .tuning import (
    Recommendation,
    TuningResult,
    gain_map,
    linear_metrics,
    pareto_mask,
    recommend,
    recommend_trigger,
    trigger_map,
    tune,
)

__all__ = [
    "FrozenLoop",
    "Linearisation",
    "freeze_held_states",
    "linearise",
    "linearise_at_set_point",
    "linearise_loop",
    "set_estimate",
    "spectral_abscissa",
    "damping_ratio",
    "eigenvalue_distance",
    "backstepping_error_matrix",
    "StabilityMap",
    "stability_map",
    "set_point_state",
    "ResponseMetrics",
    "response_metrics",
    "true_errors",
    "parameter_error_trace",
    "peak_torque_trace",
    "settling_time",
    "RunSpec",
    "ScenarioTask",
    "row_columns",
    "SweepDesign",
    "Distribution",
    "parse_distribution",
    "Executor",
    "SerialExecutor",
    "LocalExecutor",
    "DaskExecutor",
    "resolve_executor",
    "Progress",
    "RunTable",
    "CorruptTableError",
    "failure_report",
    "evaluate",
    "run_sweep",
    "summarise",
    "load_table",
    "SweepResult",
    "linear_metrics",
    "gain_map",
    "trigger_map",
    "pareto_mask",
    "recommend",
    "recommend_trigger",
    "Recommendation",
    "TuningResult",
    "tune",
    "SlotineLiGains",
    "slotine_li_case",
    "compare",
    "Comparison",
    "CONTROLLERS",
]
