"""How long an output waits, after its inputs return, before it is trusted again."""
from __future__ import annotations


class Warmup:
    """An output whose inputs were lost is trusted again only ``n`` samples after they return:
    the filters restart from their held (stale) or quasi-static states and need a few of their
    time constants to settle. The slowest of the restarted loops, the wheel-force observer at
    20 Hz / zeta 1, settles (2 %) in about 4 / (zeta w_n) = 32 ms; 10 samples give three times that.
    At start-up the flag is not delayed: every filter starts from its prior as it always did."""

    __slots__ = ("n", "run")

    def __init__(self, n: int = 10) -> None:
        self.n = n
        self.run = n

    def __call__(self, ok: bool) -> bool:
        self.run = self.run + 1 if ok else 0
        return ok and self.run >= self.n
