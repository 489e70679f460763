"""Progress of a solve's setup (reading faces, contact lines, patches, the ray caster, buried points):
the stages before the first shot report like shooting does, so a large scene shows what it is doing
from its first second, and the callback can cancel any of them."""
import time
from dataclasses import dataclass

from .errors import Cancelled

EVERY = 0.5     # seconds between reports within a stage


@dataclass
class Progress:
    shots: int
    residual: float
    elapsed: float
    stage: str
    eta: float | None = None


class Stages:
    """report(stage, done) calls the callback with a Progress (stage: what is being done, e.g.
    'reading 124,789 triangles'; done: the fraction of that stage, for its ETA); a callback that
    returns False cancels the setup (Cancelled is raised)."""

    def __init__(self, callback=None, t_start=None):
        self.callback = callback
        self.t_start = time.perf_counter() if t_start is None else t_start
        self._stage, self._since, self._last = None, 0.0, -1e9

    def __call__(self, stage, done=None):
        if self.callback is None:
            return
        now = time.perf_counter()
        if stage != self._stage:
            self._stage, self._since = stage, now
        elif now - self._last < EVERY:
            return
        self._last = now
        eta = None
        if done is not None and 0 < done < 1:
            eta = (now - self._since) * (1 - done) / done
        if self.callback(Progress(0, 1.0, now - self.t_start, stage, eta)) is False:
            raise Cancelled(f"cancelled while {stage}")


QUIET = Stages()


def row_bands(H, W, texels, rows=None, even=False):
    """(r0, r1) row bands covering H rows of W texels, each at most `texels` texels (or `rows`
    rows); with even, every band but the last has an even number of rows."""
    n = int(rows) if rows else max(1, int(texels) // max(int(W), 1))
    if even and n > 1:
        n -= n % 2
    elif even:
        n = 2
    for r0 in range(0, H, n):
        yield r0, min(r0 + n, H)


def run(steps):
    """Exhaust a generator of steps (lightmap.iter_bake, unwrap.iter_unwrap, ...) and return its value."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value
