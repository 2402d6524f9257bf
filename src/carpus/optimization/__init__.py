"""Static optimisation and the QP layer it uses."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: Module -> the public names it defines, imported on first use (PEP 562).
_EXPORTS: dict[str, tuple[str, ...]] = {
    "carpus.optimization.qp": ("AbstractQPSolver", "ClarabelSolver", "OsqpSolver",
                               "ProxsuiteSolver", "QPBatch", "QPBatchResult", "QPStatus",
                               "solver_by_name"),
    "carpus.optimization.static": ("JointReactionLimits", "StaticOptimizationProblem",
                                   "StaticOptimizationResult", "static_optimization"),
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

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
