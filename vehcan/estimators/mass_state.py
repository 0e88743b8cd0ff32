"""The mass estimator's learnt state in its saved form (`vehcan.estimators.mass`; the daemon keeps
it across a restart, `vehcan.daemon.state`): the keys `MassEstimator.state` writes, the mass a saved
state stands for, and the 1-sigma an estimation restored from it starts with.

Functions of plain values and the estimator's `MassConfig`, no estimator state: they check what a
state file may say before `MassEstimator.restore` changes anything.
"""
from __future__ import annotations

import math
from collections.abc import Callable

from ..errors import VehcanError
from .mass_config import MassConfig

#: a saved state's keys: the prior, kg; the RLS's k = m R_bar(m), kg m, and its P; the updates so
#: far; the coloured-noise sum of the published 1-sigma (`ColouredNoiseSum.quadratic`)
STATE_KEYS = ("prior_kg", "theta", "p", "updates", "noise_quadratic")


def implied_mass(state: dict[str, float], *, nominal: float, fs: float, config: MassConfig,
                 mass_of: Callable[[float], float]) -> float:
    """The mass, kg, a saved ``state`` stands for, as an estimator of ``nominal`` kg sampled at
    ``fs`` Hz published it: the prior until ``release_updates_s`` of updates, else the RLS's k
    through ``mass_of`` (k -> kg), saturated at nominal - ``max_less`` / + ``max_extra``.
    VehcanError if the state is unusable (missing, non-numeric, non-finite or out-of-range
    values)."""
    try:
        vals = {k: float(state[k]) for k in STATE_KEYS}
    except (KeyError, TypeError, ValueError) as exc:
        raise VehcanError(f"mass state needs numeric {', '.join(STATE_KEYS)}: {exc}") from None
    c = config
    if not (all(math.isfinite(v) for v in vals.values()) and vals["p"] > 0
            and vals["updates"] >= 0 and vals["noise_quadratic"] >= 0
            and nominal - c.max_less <= vals["prior_kg"] <= nominal + c.max_extra):
        raise VehcanError(f"mass state out of range: {vals}")
    if vals["updates"] < c.release_updates_s * fs:
        return vals["prior_kg"]
    return min(max(mass_of(vals["theta"]), nominal - c.max_less), nominal + c.max_extra)


def restored_prior_std(mass: float, *, new_journey: bool, mass_kg: float | None, std_kg: float,
                       config: MassConfig) -> float:
    """The 1-sigma, kg, of a fresh estimation whose prior is a saved state's ``mass`` kg.
    Within a journey (``new_journey`` False: a restart after a crash or an update) it is the saved
    one, ``std_kg``, but at least ``restore_std``: the new data can correct a wrong saved value
    (`MassConfig.restore_std`). After a long gap (``new_journey``: people and luggage may have
    changed) it is the configured ``prior_std``, as after a long standstill. ``mass_kg``: the
    mass the saved file names; a state that implies another (the two parts of the file
    contradict each other) is refused. VehcanError if ``mass_kg`` or ``std_kg`` is unusable."""
    if mass_kg is not None and not abs(mass - mass_kg) <= 0.5:
        raise VehcanError(f"the saved estimator state gives {mass:.1f} kg, the file says "
                          f"{mass_kg:.1f} kg")
    if not (math.isfinite(std_kg) and std_kg >= 0.0):
        raise VehcanError(f"saved 1-sigma {std_kg!r} kg is not a finite non-negative number")
    c = config
    return c.prior_std if new_journey else max(std_kg, c.restore_std)


class MassPersistence:
    """`MassEstimator`'s saved form: what it writes, what a saved state stands for, and the
    restart from one (mixed into the estimator; uses its regression and journey start)."""

    def state(self) -> dict[str, float]:
        """The learned state as plain floats (e.g. to survive a daemon restart), keyed by
        `STATE_KEYS`."""
        return {"prior_kg": self._prior, "theta": self._rls.theta, "p": self._rls.P,
                "updates": float(self.updates), "noise_quadratic": self._noise.quadratic}

    def implied_mass(self, state: dict[str, float]) -> float:
        """The mass, kg, that ``state()``'s output stands for (what this estimator published when
        it was saved); VehcanError if the state is unusable (missing, non-numeric, non-finite or
        out-of-range values). Changes nothing."""
        return implied_mass(state, nominal=self.nominal, fs=self._fs, config=self.config,
                                       mass_of=self._mass_of)

    def restore(self, state: dict[str, float], *, new_journey: bool = False,
                mass_kg: float | None = None, std_kg: float = 0.0) -> None:
        """Start from ``state()``'s output: a fresh estimation whose prior is the saved estimate,
        with the 1-sigma `restored_prior_std` gives (the saved ``std_kg``, at least
        ``restore_std``, within a journey; ``prior_std`` after a long gap, ``new_journey``).
        ``mass_kg``: the mass the saved file names; a state that implies another is refused.
        VehcanError, and nothing changed, if the state is unusable."""
        mass = self.implied_mass(state)
        self._new_journey(mass, restored_prior_std(
            mass, new_journey=new_journey, mass_kg=mass_kg, std_kg=std_kg, config=self.config))
