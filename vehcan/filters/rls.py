"""Scalar recursive least squares for y = theta * phi (+ noise), with optional forgetting, and the
exact noise variance of such a fit when the regressor's noise is coloured by a known filter."""
from __future__ import annotations

import copy
import math
from operator import mul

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
    ``quadratic`` = sum_ij phi_i phi_j E[n_i n_j].

    Stationary noise (the filter has run for ever): with the filter in state-space form
    (A, B, C, D) and P its stationary state covariance (P = A P A' + B B'), E[n_i n_j] = rho(i - j),
    rho(0) = C P C' + D^2 and rho(l) = C A^(l-1) u for l >= 1, u = A P C' + B D, so the cross term
    sum_{i<n} phi_i rho(n - i) = C s_n with s_n = A s_(n-1) + u phi_(n-1): exact, O(n^2) per
    sample in the filter order n, no history kept.

    After ``restart(N)`` (the filter was reset on the steady state of the mean of N noisy samples)
    the noise before the restart is gone from the state, i.e. C A^i P A^j' C' leaves E[n_i n_j],
    and the mean's error e (variance 1 / N) enters as e C A^i z_1 (z_1: the steady state of a
    unit input). With v = sum_i phi_i C A^i that is -v P v' + (v z_1)^2 / N for the segment.
    """

    def __init__(self, filt) -> None:
        a, b, c, d = state_space(filt)
        n = len(b)
        cov = np.linalg.solve(np.eye(n * n) - np.kron(a, a), np.outer(b, b).ravel()).reshape(n, n)
        self._cov = (0.5 * (cov + cov.T)).tolist()
        self.rho0 = float(c @ cov @ c + d * d)
        self._u = (a @ cov @ c + b * d).tolist()
        self._a = a.tolist()
        self._at = a.T.tolist()
        self._c = c.tolist()
        probe = copy.deepcopy(filt)
        probe.reset(1.0)
        self._z1 = [v for row in probe.z for v in row]
        self.clear()

    @property
    def quadratic(self) -> float:
        if self._cached is None:
            self._cached = self._stationary + self._closed + self._segment()
        return self._cached

    def _segment(self) -> float:
        """The open segment's restart terms."""
        if not self._fresh:
            return 0.0
        v = self._v
        vpv = sum([vi * sum(map(mul, row, v)) for vi, row in zip(v, self._cov)])
        mean_err = sum(map(mul, v, self._z1)) ** 2 / self._baseline_n \
            if self._baseline_n else 0.0
        return mean_err - vpv

    def clear(self) -> None:
        """Forget everything (a new estimation; the noise counts as stationary until a restart)."""
        self._stationary = 0.0
        self._closed = 0.0
        self._fresh = False
        self._baseline_n = 0
        self._s = [0.0] * len(self._c)
        self._v = [0.0] * len(self._c)
        self._ca = list(self._c)
        self._cached: float | None = None

    def restore(self, quadratic: float) -> None:
        """Start from a saved ``quadratic`` (the filter itself restarts before it is used)."""
        self.clear()
        self._stationary = float(quadratic)
        self._cached = None

    def restart(self, baseline_samples: int = 0) -> None:
        """The filter was restarted from the steady state of the mean of ``baseline_samples``
        noisy samples (0: of a noise-free value)."""
        self._closed += self._segment()
        self._fresh = True
        self._baseline_n = int(baseline_samples)
        self._s = [0.0] * len(self._s)
        self._v = [0.0] * len(self._v)
        self._ca = list(self._c)
        self._cached = None

    def step(self, phi: float) -> None:
        if phi:
            self._cached = None
        # sum(map(mul, x, y)): the products summed in order from 0, as sum(x * y for ...), in C
        s = self._s
        cross = sum(map(mul, self._c, s))
        self._stationary += phi * (self.rho0 * phi + 2.0 * cross)
        self._s = [sum(map(mul, row, s)) + ui * phi for row, ui in zip(self._a, self._u)]
        if self._fresh:
            ca = self._ca                       # C A^i, i samples after the restart
            if phi:
                self._v = [vi + phi * ci for vi, ci in zip(self._v, ca)]
            self._ca = [sum(map(mul, ca, col)) for col in self._at]
