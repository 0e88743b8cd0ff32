"""Scalar recursive least squares for y = theta * phi (+ noise), with optional forgetting, and the
exact noise variance of such a fit when the regressor's noise is coloured by a known filter."""
from __future__ import annotations

import copy
import math

import numpy as np


class ScalarRLS:
    """theta_hat and its (unscaled) covariance P; ``update`` returns the new estimate.

    P is the inverse information sum(phi^2 / lambda^k) ^ -1 times the residual variance ``r``,
    i.e. the estimate's variance if the residuals were white with variance r. ``p0`` is kept: the
    prior's weight in the estimate is (r / p0) / (r / P).
    """

    def __init__(self, *, theta0: float, p0: float, forgetting: float = 1.0, r: float = 1.0) -> None:
        if not (p0 > 0 and 0.9 < forgetting <= 1.0 and r > 0):
            raise ValueError("ScalarRLS needs p0 > 0, 0.9 < forgetting <= 1, r > 0")
        self.theta = float(theta0)
        self.P = float(p0)
        self.p0 = float(p0)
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


def state_space(filt) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(A (n, n), B (n,), C (n,), D) of a one-sample-at-a-time linear filter whose state is the
    nested list ``filt.z`` (e.g. ``SosFilter``): z' = A z + B x, y = C z + D x. Found by probing
    a copy with unit states and a unit input, so it holds for any such filter."""
    probe = copy.deepcopy(filt)
    shape = [len(row) for row in probe.z]
    n = sum(shape)

    def load(vec: np.ndarray) -> None:
        k = 0
        for row in probe.z:
            for j in range(len(row)):
                row[j] = float(vec[k])
                k += 1

    def flat() -> np.ndarray:
        return np.array([v for row in probe.z for v in row])

    a = np.zeros((n, n))
    c = np.zeros(n)
    for j in range(n):
        load(np.eye(n)[j])
        c[j] = probe.step(0.0)
        a[:, j] = flat()
    load(np.zeros(n))
    d = probe.step(1.0)
    b = flat()
    return a, b, c, float(d)


class ColouredNoiseSum:
    """Variance of sum_i phi_i n_i, where n is unit-variance white noise passed through ``filt``
    and phi the sequence given to ``step`` (0 for samples that do not enter the sum):
    ``quadratic`` = sum_ij phi_i phi_j rho(i - j), rho the filtered noise's autocorrelation.

    With the filter in state-space form (A, B, C, D) and P its stationary state covariance
    (P = A P A' + B B'), rho(0) = C P C' + D^2 and rho(l) = C A^(l-1) u for l >= 1, u = A P C' + B D,
    so the cross term sum_{i<n} phi_i rho(n - i) = C s_n with s_n = A s_(n-1) + u phi_(n-1): exact,
    O(n^2) per sample in the filter order n, no history kept.
    """

    def __init__(self, filt) -> None:
        a, b, c, d = state_space(filt)
        n = len(b)
        cov = np.linalg.solve(np.eye(n * n) - np.kron(a, a), np.outer(b, b).ravel()).reshape(n, n)
        cov = 0.5 * (cov + cov.T)
        self.rho0 = float(c @ cov @ c + d * d)
        self._u = (a @ cov @ c + b * d).tolist()
        self._a = a.tolist()
        self._c = c.tolist()
        self.quadratic = 0.0
        self._s = [0.0] * n

    def clear(self) -> None:
        """Forget everything (a new estimation)."""
        self.quadratic = 0.0
        self.restart()

    def restart(self) -> None:
        """The filter was restarted: later noise is uncorrelated with earlier noise."""
        self._s = [0.0] * len(self._s)

    def step(self, phi: float) -> None:
        s = self._s
        cross = sum(ci * si for ci, si in zip(self._c, s))
        self.quadratic += phi * (self.rho0 * phi + 2.0 * cross)
        self._s = [sum(aij * sj for aij, sj in zip(row, s)) + ui * phi
                   for row, ui in zip(self._a, self._u)]
