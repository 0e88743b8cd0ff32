"""What the strategy has learnt that outlives a restart (the daemon saves and restores it)."""
from __future__ import annotations


class LearnedState:
    """`vehcan.estimators.strategy.Strategy`'s persistence: the mass estimate and its
    estimator's state (`MassEstimator.state` / ``restore``)."""

    def learned_state(self) -> dict:
        """What this strategy has learned that outlives a restart: the mass estimate, kg, its
        1-sigma, kg, whether it counts as converged, whether the drive has taught it all it can
        (`MassEstimator.learnt`: the radius's tolerance aside), and the estimator's own state."""
        return {"mass": self.mass.mass, "std": self.mass.std, "converged": self.mass.converged,
                "learnt": self.mass.learnt()[1], "estimator": self.mass.state()}

    def restore_learned(self, estimator: dict, *, new_journey: bool, mass_kg: float | None = None,
                        std_kg: float = 0.0) -> None:
        """Start from ``learned_state()['estimator']`` (`MassEstimator.restore`: the saved mass
        ``mass_kg`` with 1-sigma ``std_kg`` becomes the prior of a fresh estimation); raises
        VehcanError, changing nothing, if it is unusable or contradicts ``mass_kg``."""
        self.mass.restore(estimator, new_journey=new_journey, mass_kg=mass_kg, std_kg=std_kg)
