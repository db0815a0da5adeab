"""The one error type of the scenario language.

Every problem found in a scenario (YAML syntax, an unknown key, a wrong type, a value out of
bounds, a missing mesh file, an inconsistent cross-reference) is raised as a :class:`ScenarioError`
that names the file, the 1-based line and the dotted key, so a user can go straight to it.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class ScenarioError(Exception):
    """A user error in a scenario.

    Attributes
    ----------
    file: the scenario file (or ``"--set"`` for a command-line override), may be None.
    line: 1-based line number in ``file``, or None when unknown.
    key: dotted key path such as ``blocks[0].shape.radius``, or None.
    message: what is wrong, in one sentence or two.
    """

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 key: str | None = None) -> None:
        self.file = file
        self.line = line
        self.key = key
        self.message = " ".join(str(message).split())  # one paragraph
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = []
        if self.file is not None:
            parts.append(str(self.file))
        if self.line is not None:
            parts.append(f"line {self.line}")
        if self.key:
            parts.append(f"key '{self.key}'")
        where = ", ".join(parts)
        return f"{where}: {self.message}" if where else self.message

    def __reduce__(self):  # keep pickling (multiprocessing sweeps) working with keyword-only args
        return (_rebuild, (self.message, self.file, self.line, self.key))


def _rebuild(message, file, line, key):
    return ScenarioError(message, file=file, line=line, key=key)


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest candidate, or ``""`` if none is close."""
    close = difflib.get_close_matches(str(word), [str(c) for c in candidates], n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def format_key(path: tuple) -> str:
    """Dotted key of a path tuple: ``('blocks', 0, 'shape')`` -> ``blocks[0].shape``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out
