"""The status line ``vehcan run`` logs every `INTERVAL_S` (10 s) unless ``--quiet``: the plain
summary (`vehcan.monitor.plain`) of the service's own latest estimate as it goes out (masked by
its inputs' health, as the loop publishes it), its loop's late ticks and its frame and tick
rates since the previous line. It goes to the ``vehcan`` logger, i.e. the journal.

`StatusLine.attach` hooks it onto `Service.tick` from outside (the loop module is at its size
limit): it runs in the loop's thread, after each tick, on the service's clock, so a test's fake
clock drives it and no other thread reads the service's state while the loop changes it.
"""
from __future__ import annotations

import logging
import math

from ..degradation import mask
from ..estimators.types import Estimates
from ..monitor.plain import MODULES as PLAIN_MODULES
from ..monitor.plain import Summary, format_line
# the modules of the status frame and the validity flag each one stands for: the loop's table
from .loop import _MODULES

MODULES = dict(_MODULES)        # module -> the `Estimates` validity field it stands for

log = logging.getLogger("vehcan")

INTERVAL_S = 10.0


def _ok(flag) -> bool:
    return bool(flag) if isinstance(flag, bool) else bool(flag.all())


class StatusLine:
    """Logs `summary` as one line every ``interval_s`` (s, default `INTERVAL_S`) of the
    service's clock, the first one interval after the first tick."""

    def __init__(self, service, *, interval_s: float | None = None, logger=log) -> None:
        self.service = service
        self.interval_s = INTERVAL_S if interval_s is None else interval_s
        self.logger = logger
        self._next: float | None = None
        self._since = (0.0, 0, 0)         # (s, frames received, ticks) at the previous line
        self._failed = False

    def attach(self) -> StatusLine:
        """Call `poll` after each of the service's ticks."""
        tick = self.service.tick

        def tick_and_report():
            result = tick()
            self.poll(self.service.clock())
            return result

        self.service.tick = tick_and_report
        return self

    def _mark(self, now: float) -> None:
        self._next = now + self.interval_s
        self._since = (now, self.service.ingest.stats.frames, self.service.ticks)

    def poll(self, now: float) -> str | None:
        """The line, logged, if one is due at ``now`` (s); None otherwise. Never raises: a
        failure is logged once and the service goes on without its status line."""
        if self._failed:
            return None
        if self._next is None:
            self._mark(now)
            return None
        if now < self._next:
            return None
        try:
            line = format_line(self.summary(now))
        except Exception:                  # noqa: BLE001 - a status line never stops the loop
            self._failed = True
            self.logger.warning("status line failed; no further status lines", exc_info=True)
            return None
        self.logger.info("status: %s", line)
        self._mark(now)
        return line

    def summary(self, now: float) -> Summary:
        s = self.service
        inputs = s.ingest.inputs_ok(now)
        lost = [name for name, ok in inputs.items() if not ok]
        e = s.latest
        if lost and len(lost) == len(inputs):
            e = Estimates()                # nothing measured: nothing goes out valid
        elif lost:
            e = mask(e, lost)              # what depends on a lost input goes out invalid
        t0, frames0, ticks0 = self._since
        dt = now - t0
        stats = s.ingest.stats
        return Summary(
            modules_bad=tuple(m for m in PLAIN_MODULES if not _ok(getattr(e, MODULES[m]))),
            vx=e.vx if e.vx_valid else math.nan,
            mass=e.mass if e.mass_valid else math.nan, mass_std=e.mass_std,
            mass_converged=bool(e.mass_converged),
            mu=e.mu if e.mu_valid else math.nan,
            inputs_lost=tuple(lost), inputs_total=len(inputs),
            late_ticks=s.rate.late_ticks, dropped=stats.rejected + stats.repeated,
            rx_per_s=(stats.frames - frames0) / dt if dt > 0 else None,
            pub_hz=(s.ticks - ticks0) / dt if dt > 0 else None)
