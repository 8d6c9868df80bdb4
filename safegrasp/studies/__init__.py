"""Studies on exact simulations: critical values, Monte Carlo and grid sweeps, the estimator study."""
from .critical import CriticalResult, critical_value
from .estimator_study import EstimatorStudy, estimator_study
from .sweep import SweepResult, sweep

__all__ = ["critical_value", "CriticalResult", "sweep", "SweepResult", "estimator_study", "EstimatorStudy"]
