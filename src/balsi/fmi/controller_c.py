"""The controller FMU's mathematics as C, translated from the equations the other paths run.

:func:`controller_equations` writes ``balsi_control_equations.h`` into a controller
export, beside the model's ``balsi_model.h`` (:mod:`balsi.fmi.model_c`): the
certainty-equivalence law, its gains, the trigger's V and margin
(:mod:`balsi.control.law_equations`), the reference generators
(:mod:`balsi.control.reference_equations`), the Gram matrix of the moments
(:mod:`balsi.identify.moment_equations`) and their integration error
(:mod:`balsi.identify.resolution_equations`), translated by
:func:`balsi.core.equations_c.c_source` with the prefix ``balsi_``, so the law's external
``mass_and_bias`` is the model's ``balsi_mass_and_bias``. What stays hand-written C in
``fmus/models/BaLSIController`` is the FMU around them: sampling, the hold compensation,
the Hermite quadrature, the torque hypotheses, the events, the update and which generator
the parameters choose.
"""

from __future__ import annotations

from ..control.law_equations import EXTERNALS, LAW_FUNCTIONS, LEVEL_FUNCTIONS
from ..control.reference_equations import REFERENCE_FUNCTIONS
from ..core.equations import parse_all
from ..core.equations_c import c_source
from ..core.errors import InvalidArgumentError
from ..identify.moment_equations import moment_gram
from ..identify.resolution_equations import RESOLUTION_FUNCTIONS

__all__ = ["CONTROL_EQUATIONS_HEADER", "N_TORQUE_SOURCES", "controller_equations"]

#: The header the controller's C includes after ``balsi_model.h``.
CONTROL_EQUATIONS_HEADER = "balsi_control_equations.h"
#: The torque hypotheses the FMU keeps as columns of its moments (``N_SOURCES`` of model_data.h).
N_TORQUE_SOURCES = 5


def controller_equations(n_dof: int, n_params: int) -> dict[str, str]:
    """``{CONTROL_EQUATIONS_HEADER: source}`` for a controller of n joints and p parameters.

    The moments' columns are the p parameters and the :data:`N_TORQUE_SOURCES` torque
    hypotheses (``NQ`` of ``model_data.h``).

    Parameters
    ----------
    n_dof, n_params : int
        Sizes of q and θ.

    Raises
    ------
    InvalidArgumentError
        If a size is not a positive int.

    Examples
    --------
    >>> src = controller_equations(2, 7)[CONTROL_EQUATIONS_HEADER]
    >>> "static inline void balsi_ce_output(" in src, "balsi_mass_and_bias(q, qd, theta, c, M, b);" in src
    (True, True)
    >>> "static inline void balsi_sinusoid(" in src
    True
    """
    for value, label in ((n_dof, "n_dof"), (n_params, "n_params")):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InvalidArgumentError(f"{label}: expected a positive int, got {value!r}")
    law = parse_all(LAW_FUNCTIONS + LEVEL_FUNCTIONS + REFERENCE_FUNCTIONS, {"N": n_dof}, EXTERNALS)
    gram = parse_all([moment_gram], {"M": n_dof, "PU": n_params + N_TORQUE_SOURCES - 1})
    resolution = parse_all(RESOLUTION_FUNCTIONS, {"M": n_dof, "K": n_params + N_TORQUE_SOURCES})
    source = c_source(law + gram + resolution, "balsi_", guard="BALSI_CONTROL_EQUATIONS_H")
    sizes = (f"/* the sizes these functions were written out for (checked against controller_layout.h) */\n"
             f"#define BALSI_CONTROL_N_DOF {n_dof}\n#define BALSI_CONTROL_NQ {n_params + N_TORQUE_SOURCES}\n\n")
    end = source.rindex("#endif")
    return {CONTROL_EQUATIONS_HEADER: source[:end] + sizes + source[end:]}
