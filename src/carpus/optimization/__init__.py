"""Static optimisation and the QP layer it uses."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
__getattr__, __dir__ = lazy_exports(__name__, globals())

if TYPE_CHECKING:
    from carpus.optimization.qp import (
        AbstractQPSolver,
        ClarabelSolver,
        OsqpSolver,
        ProxsuiteSolver,
        QPBatch,
        QPBatchResult,
        QPStatus,
        solver_by_name,
    )
    from carpus.optimization.static import (
        JointReactionLimits,
        StaticOptimizationProblem,
        StaticOptimizationResult,
        static_optimization,
    )

    __all__ = [
        "AbstractQPSolver",
        "ClarabelSolver",
        "OsqpSolver",
        "ProxsuiteSolver",
        "QPBatch",
        "QPBatchResult",
        "QPStatus",
        "solver_by_name",
        "JointReactionLimits",
        "StaticOptimizationProblem",
        "StaticOptimizationResult",
        "static_optimization",
    ]
