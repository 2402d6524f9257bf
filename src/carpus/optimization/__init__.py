"""Static optimisation and the QP layer it uses."""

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
