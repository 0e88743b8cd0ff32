"""Small IIR filters that run one sample at a time (second-order sections, direct form II transposed)."""
from __future__ import annotations

import math

import numpy as np


def butter2(kind: str, cutoff_hz: float, fs: float) -> tuple[float, float, float, float, float, float]:
    """Second-order Butterworth section (b0, b1, b2, 1, a1, a2), bilinear transform with the cutoff
    pre-warped: the coefficients of scipy.signal.butter(2, cutoff_hz, kind, fs=fs) (tested), in
    closed form so that the estimator does not import scipy.signal (~0.9 s)."""
    if not 0.0 < cutoff_hz < 0.5 * fs:
        raise ValueError(f"cutoff {cutoff_hz} Hz must lie in (0, {0.5 * fs}) Hz")
    k = math.tan(math.pi * cutoff_hz / fs)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    a1 = 2.0 * (k * k - 1.0) * norm
    a2 = (1.0 - math.sqrt(2.0) * k + k * k) * norm
    if kind == "lowpass":
        b0 = k * k * norm
        return b0, 2.0 * b0, b0, 1.0, a1, a2
    if kind == "highpass":
        return norm, -2.0 * norm, norm, 1.0, a1, a2
    raise ValueError(f"kind {kind!r}: lowpass or highpass")


class SosFilter:
    """A cascade of biquads designed once; ``step(x)`` filters one sample. State starts at rest."""

    def __init__(self, sos: np.ndarray) -> None:
        self.sos = np.asarray(sos, float).reshape(-1, 6)
        self._sections = [tuple(float(v) for v in row) for row in self.sos]
        self.z = [[0.0, 0.0] for _ in self._sections]

    @classmethod
    def design(cls, *, fs: float, highpass_hz: float | None = None, lowpass_hz: float | None = None,
               order: int = 2) -> "SosFilter":
        """Butterworth high-pass and/or low-pass (second order each) at sampling rate ``fs``."""
        if order != 2:
            raise ValueError("only second-order sections are designed here")
        rows = []
        if highpass_hz is not None:
            rows.append(butter2("highpass", highpass_hz, fs))
        if lowpass_hz is not None:
            rows.append(butter2("lowpass", lowpass_hz, fs))
        return cls(np.array(rows))

    def reset(self, x0: float = 0.0) -> None:
        """Reset to the steady state of a constant input ``x0`` (0: at rest), section by section
        (what scipy.signal.sosfilt_zi(sos) * x0 gives)."""
        x = x0
        for z, (b0, b1, b2, _, a1, a2) in zip(self.z, self._sections):
            y = x * (b0 + b1 + b2) / (1.0 + a1 + a2)        # the section's DC output
            z[1] = b2 * x - a2 * y
            z[0] = b1 * x - a1 * y + z[1]
            x = y

    def step(self, x: float) -> float:
        for z, (b0, b1, b2, _, a1, a2) in zip(self.z, self._sections):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        return x


class FohSecondOrder:
    """w_n^2 / (s^2 + 2 zeta w_n s + w_n^2) discretised exactly for inputs that are linear between
    samples (first-order hold): the same lag as a continuous observer of that bandwidth sampled at
    the same rate, e.g. the longitudinal-force observer."""

    def __init__(self, *, fs: float, natural_hz: float, damping: float) -> None:
        from scipy.linalg import expm

        wn = 2 * math.pi * natural_hz
        dt = 1.0 / fs
        a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * damping * wn]])
        b = np.array([0.0, wn * wn])
        m = np.zeros((4, 4))
        m[:2, :2] = a * dt
        m[:2, 2] = b * dt
        m[2, 3] = 1.0
        e = expm(m)
        self._phi, self._g0, self._g1 = e[:2, :2], e[:2, 2], e[:2, 3]
        # the same numbers as floats: the per-sample step is scalar arithmetic (numpy's per-call
        # cost on 2-vectors is several times the flops)
        (self._p00, self._p01), (self._p10, self._p11) = self._phi.tolist()
        self._a0, self._a1 = self._g0.tolist()
        self._b0, self._b1 = self._g1.tolist()
        self._x0 = self._x1 = 0.0
        self._u = 0.0

    @property
    def x(self) -> np.ndarray:
        """State (2,): output and its rate (a copy)."""
        return np.array([self._x0, self._x1])

    def reset(self, x0: float = 0.0) -> None:
        self._x0, self._x1 = float(x0), 0.0
        self._u = x0

    def step(self, u: float) -> float:
        """x+ = Phi x + G0 u0 + G1 (u1 - u0); returns the output x[0]."""
        u0 = self._u
        du = u - u0
        x0, x1 = self._x0, self._x1
        self._x0 = self._p00 * x0 + self._p01 * x1 + self._a0 * u0 + self._b0 * du
        self._x1 = self._p10 * x0 + self._p11 * x1 + self._a1 * u0 + self._b1 * du
        self._u = u
        return self._x0
