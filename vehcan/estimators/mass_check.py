"""The mass against the journey's own data: a car's mass does not change while it drives.

The mass estimator (`vehcan.estimators.mass`) fits k = m R in  sum M = k a  over the whole journey
and never forgets. Data that contradict what the journey has already taught it are therefore
not news about the mass (people and luggage change only at a standstill, which starts a new
journey) but a sign that the forces or the accelerometer lie: a forged or mis-scaled torque (a
sender 30 % high moved the persisted mass +25 % in 2 s, published valid), a brake gain far off
its spec, a wheel force observer fed nonsense that passed E2E. This box fits the same
band-passed pair over a short memory (``window_s``, exponential) and compares its k with the
journey's:

    |k_recent / k_journey - 1| > max(rel_tolerance, k_sigma * sqrt(s_r^2 + s_j^2))

with s_r^2 = accel_var / sum(phi^2) (the recent fit's relative variance: the band-passed
accelerometer noise over the window's excitation; the band-pass's colour and its noise-power
fraction cancel to first order) and s_j the journey's relative data 1-sigma. It judges only
once the journey has learnt the mass (its data 1-sigma below ``learnt_rel``) and the window is
informative (s_r <= ``informative_rel``). ``rel_tolerance`` (10 %) is above what honest data
disagree by between events (brake balance and pitch: 1 % measured; a brake gain off its spec
before it is learnt: up to 20 %, which then also holds the mass, as it should).

When they disagree: the journey's regression goes back to where it stood ``window_s`` before
(snapshots every ``window_s`` / 2: what the contradicting window taught it is undone), holds
(no update) while the disagreement lasts, and says so (`disagreeing`): the forces that rest on
the lying inputs go out invalid. The disagreement ends when an informative window agrees again.
"""
from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import dataclass

from ..errors import require_positive_fields


@dataclass(frozen=True, kw_only=True)
class MassCheckConfig:
    """Bounds of the check ([tuning.mass_check]; module docstring)."""

    window_s: float = 0.3           # s, memory of the recent fit
    rel_tolerance: float = 0.1      # 1, least disagreement that counts
    k_sigma: float = 4.0            # sigma, of the two fits' combined 1-sigma
    informative_rel: float = 0.03   # 1, the recent fit's relative 1-sigma must be below this
    learnt_rel: float = 0.02        # 1, the journey's data 1-sigma must be below this

    def __post_init__(self) -> None:
        require_positive_fields(self)


class MassCheck:
    """The recent fit and the journey's snapshots, at sample rate ``fs`` Hz."""

    def __init__(self, fs: float, accel_var: float, config: MassCheckConfig = MassCheckConfig()) -> None:
        self.config = config
        self._fs = float(fs)
        self._decay = math.exp(-1.0 / (fs * config.window_s))
        self._snap_every = max(1, round(0.5 * config.window_s * fs))
        self.accel_var = float(accel_var)
        self._spp = self._spy = 0.0
        self._samples = 0
        self._snapshots: deque = deque(maxlen=3)
        self.disagreeing = False
        self.disagreements = 0          # windows found contradicting the journey (counted)

    def reset(self) -> None:
        """A new journey: nothing to compare with."""
        self._spp = self._spy = 0.0
        self._snapshots.clear()
        self.disagreeing = False

    def step(self, journey, phi: float | None, y: float, k: float, data_rel: float) -> bool:
        """One sample: ``phi`` / ``y`` the band-passed pair the journey's regression would take
        (None: no update this sample), ``k`` its estimate, ``data_rel`` its relative data
        1-sigma; ``journey`` is an object whose ``snapshot()`` / ``rollback(s)`` save and roll back
        the regression. Returns whether the journey may learn from this sample."""
        self._spp *= self._decay
        self._spy *= self._decay
        self._samples += 1
        if not self.disagreeing and self._samples % self._snap_every == 0:
            self._snapshots.append(journey.snapshot())
        if phi is None:
            return False
        self._spp += phi * phi
        self._spy += phi * y
        c = self.config
        if not (data_rel <= c.learnt_rel and self._spp > 0.0 and k != 0.0):
            return not self.disagreeing
        s_r = math.sqrt(self.accel_var / self._spp)
        if s_r > c.informative_rel:
            return not self.disagreeing
        off = abs(self._spy / (self._spp * k) - 1.0)
        bound = max(c.rel_tolerance, c.k_sigma * math.hypot(s_r, data_rel))
        if off > bound and not self.disagreeing:
            self.disagreeing = True
            self.disagreements += 1
            if len(self._snapshots) == self._snapshots.maxlen:
                journey.rollback(self._snapshots[0])
            self._snapshots.clear()
        elif off <= bound:
            self.disagreeing = False
        return not self.disagreeing


def snapshot_of(*parts) -> tuple:
    """Copies of the regression's parts, to roll back to."""
    return copy.deepcopy(parts)
