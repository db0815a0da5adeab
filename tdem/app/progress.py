"""Progress bars for the long phases of a command (drapery installation, a run, a sweep, the
trials of diagnose and calibrate), on stderr with their rate and the time left (tqdm).

Shown only when stderr is a terminal (``enabled=None``), so logs, pipes and the test suite stay
quiet; the engine knows nothing of them: it calls plain callbacks (``progress(t, duration)``).
"""

from __future__ import annotations

import sys

from tqdm import tqdm


def _on_terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # a replaced or closed stderr
        return False


def bar(total: float | None, desc: str, unit: str, enabled: bool | None = None,
        scale: float | None = None) -> tqdm:
    """A tqdm bar on stderr of ``total`` ``unit`` (None: unknown), quiet unless ``enabled`` (None:
    when stderr is a terminal). ``scale`` sets how a float total is shown (simulated seconds)."""
    show = _on_terminal() if enabled is None else enabled
    return tqdm(total=total, desc=desc, unit=unit, disable=not show, file=sys.stderr,
                dynamic_ncols=True, mininterval=0.5, leave=True, unit_scale=False,
                bar_format=None if scale is None else
                "{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} {unit} "
                "[{elapsed}<{remaining}, {rate_fmt}]")


class _Bar:
    """What both bars share: closing, and use as a context manager."""

    bar: tqdm

    def close(self) -> None:
        self.bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SimulatedTime(_Bar):
    """A bar over simulated time: pass as ``progress`` to tdem.simulation.run or
    tdem.installation.install, which call it with (t, duration) [s]; ``close()`` when done."""

    def __init__(self, desc: str, duration: float, enabled: bool | None = None):
        self.bar = bar(float(duration), desc, "sim s", enabled, scale=1.0)
        self._t = 0.0

    def __call__(self, t: float, duration: float) -> None:
        if self.bar.disable:
            return
        if duration != self.bar.total:
            self.bar.total = float(duration)
        t = min(float(t), float(duration))
        self.bar.update(t - self._t)
        self._t = t



class Count(_Bar):
    """A bar over a count of things (runs of a sweep, trials of diagnose or calibrate): call
    ``step(n)`` as they finish; ``close()`` when done."""

    def __init__(self, desc: str, total: int | None, unit: str, enabled: bool | None = None):
        self.bar = bar(total, desc, unit, enabled)

    def step(self, n: int = 1, note: str | None = None) -> None:
        self.bar.update(n)
        if note:
            self.bar.set_postfix_str(note, refresh=False)

    def write(self, text: str) -> None:
        """A line of text above the bar (or plain to stderr when the bar is off)."""
        if self.bar.disable:
            sys.stderr.write(text + "\n")
        else:
            self.bar.write(text, file=sys.stderr)

