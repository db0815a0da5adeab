"""`pytest --world-log FILE`: one line per World the tests build in their own processes, and the
totals at the end, to see how much of the suite is spent building Worlds (their kernels compile on
construction) and how many take a gone World's fields (tdem.fieldpool).

Each line, tab-separated: process id, test, spheres, bodies, facets, wires, where its fields came
from (reused: all from a gone World's, partly, new), seconds of wall and of CPU in
``World.__init__``, Taichi's field trees after it (they fall when the suite restarts Taichi,
conftest.taichi_field_trees), how many other Worlds of its layout were alive then (a World on
new fields beside a live one of its layout compiled again: could that one be gone?), and how many
kernel first calls of its construction took a gone World's compiled instance instead of tracing
(tdem.kernel_reuse). The tdem commands the tests run as subprocesses build their Worlds elsewhere
and are not counted.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

COLUMNS = ["pid", "test", "spheres", "bodies", "facets", "wires", "fields_from", "wall_s", "cpu_s", "field_trees",
           "alive_same_layout", "kernels_handed_on"]


def install(path: str) -> None:
    """Wrap World.__init__ in this process so each construction appends its line to ``path``."""
    from tdem import backend, fieldpool, kernel_reuse
    from tdem.world import World

    built = World.__init__
    if getattr(built, "_world_log", None):
        return

    def timed(self, *args, **kwargs):
        before, handed_on = dict(fieldpool.stats), kernel_reuse.stats["reused"]
        wall, cpu = time.perf_counter(), time.process_time()
        built(self, *args, **kwargs)
        fields_from = next(k for k in ("reused", "partly", "new") if fieldpool.stats[k] > before[k])
        row = [os.getpid(), os.environ.get("PYTEST_CURRENT_TEST", "-").rsplit(" ", 1)[0], self.S, self.B,
               self.F, self.W, fields_from, f"{time.perf_counter() - wall:.3f}", f"{time.process_time() - cpu:.3f}",
               backend.snode_trees(), fieldpool._in_use.get(self._pool_set.owner, 1) - 1,
               kernel_reuse.stats["reused"] - handed_on]
        with open(path, "a") as f:  # one short append per World: lines of parallel workers stay whole
            f.write("\t".join(map(str, row)) + "\n")

    timed._world_log = True
    World.__init__ = timed


def summary(path: str) -> str:
    """The totals of a log: Worlds, their CPU seconds, and the same for those on pooled fields."""
    p = Path(path)
    rows = [line.split("\t") for line in p.read_text().splitlines()] if p.exists() else []
    at = {name: k for k, name in enumerate(COLUMNS)}
    cpu = [float(r[at["cpu_s"]]) for r in rows]
    pooled = [float(r[at["cpu_s"]]) for r in rows if r[at["fields_from"]] == "reused"]
    handed_on = sum(int(r[at["kernels_handed_on"]]) for r in rows)
    restarts, trees = 0, {}
    for r in rows:  # a process's field trees fall only when Taichi restarted
        n = int(r[at["field_trees"]])
        restarts += n < trees.get(r[0], 0)
        trees[r[0]] = n
    return (f"world log {path}: {len(rows)} Worlds built in {len({r[0] for r in rows})} test processes, "
            f"{sum(cpu):.0f} s of CPU in World(); {len(pooled)} of them wholly on a gone World's fields "
            f"(tdem.fieldpool), {sum(pooled):.0f} s, {handed_on} kernels handed on untraced (tdem.kernel_reuse); "
            f"Taichi restarted {restarts} times between them")
