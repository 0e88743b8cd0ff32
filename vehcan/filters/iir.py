"""Small IIR filters that run one sample at a time (second-order sections, direct form II transposed)."""
from __future__ import annotations

import math

import numpy as np
from scipy import signal


class SosFilter:
    """A cascade of biquads designed once; ``step(x)`` filters one sample. State starts at rest."""

    def __init__(self, sos: np.ndarray) -> None:
        self.sos = np.asarray(sos, float).reshape(-1, 6)
        self.z = np.zeros((self.sos.shape[0], 2))

    @classmethod
    def design(cls, *, fs: float, highpass_hz: float | None = None, lowpass_hz: float | None = None,
               order: int = 2) -> "SosFilter":
        """Butterworth high-pass and/or low-pass at sampling rate ``fs`` (bilinear transform)."""
        parts = []
        if highpass_hz is not None:
            parts.append(signal.butter(order, highpass_hz, "highpass", fs=fs, output="sos"))
        if lowpass_hz is not None:
            parts.append(signal.butter(order, lowpass_hz, "lowpass", fs=fs, output="sos"))
        return cls(np.vstack(parts))

    def reset(self, x0: float = 0.0) -> None:
        """Reset to the steady state of a constant input ``x0`` (0: at rest)."""
        self.z[:] = signal.sosfilt_zi(self.sos) * x0 if x0 else 0.0

    def step(self, x: float) -> float:
        for k in range(self.sos.shape[0]):
            b0, b1, b2, _, a1, a2 = self.sos[k]
            z = self.z[k]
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
        self.x = np.zeros(2)
        self._u = 0.0

    def reset(self, x0: float = 0.0) -> None:
        self.x[:] = (x0, 0.0)
        self._u = x0

    def step(self, u: float) -> float:
        self.x = self._phi @ self.x + self._g0 * self._u + self._g1 * (u - self._u)
        self._u = u
        return float(self.x[0])
