"""Scalar recursive least squares for y = theta * phi (+ noise), with optional forgetting."""
from __future__ import annotations

import math


class ScalarRLS:
    """theta_hat and its (unscaled) covariance P; ``update`` returns the new estimate.

    P is the inverse information sum(phi^2 / lambda^k) ^ -1 times the residual variance ``r``,
    i.e. the estimate's variance if the residuals were white with variance r.
    """

    def __init__(self, *, theta0: float, p0: float, forgetting: float = 1.0, r: float = 1.0) -> None:
        if not (p0 > 0 and 0.9 < forgetting <= 1.0 and r > 0):
            raise ValueError("ScalarRLS needs p0 > 0, 0.9 < forgetting <= 1, r > 0")
        self.theta = float(theta0)
        self.P = float(p0)
        self.forgetting = float(forgetting)
        self.r = float(r)
        self.n_updates = 0

    def update(self, y: float, phi: float) -> float:
        if not (math.isfinite(y) and math.isfinite(phi)):
            return self.theta
        denom = self.forgetting * self.r + phi * self.P * phi
        gain = self.P * phi / denom
        self.theta += gain * (y - phi * self.theta)
        self.P = (self.P - gain * phi * self.P) / self.forgetting
        self.n_updates += 1
        return self.theta
