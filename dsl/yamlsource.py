"""YAML loading that remembers where every key came from.

The document is composed into PyYAML nodes and walked by hand, so each mapping key and each list
item gets its 1-based source line, stored by path tuple (``('blocks', 0, 'shape', 'radius')``).
Numbers such as ``1.0e8`` or ``1e8`` (valid YAML 1.2 floats that PyYAML's YAML 1.1 resolver reads as
strings) are read as floats. Duplicate keys are errors.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .errors import ScenarioError, format_key


class ScenarioLoader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats without a dot or exponent sign (1e8, 1.0e8)."""


ScenarioLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


@dataclass
class SourceMap:
    """Where each path of the loaded tree was written: path tuple -> (file, 1-based line)."""

    file: str
    locations: dict[tuple, tuple[str, int | None]] = field(default_factory=dict)

    def where(self, path: tuple) -> tuple[str, int | None]:
        """(file, line) of ``path``, or of its nearest recorded ancestor."""
        path = tuple(path)
        while True:
            if path in self.locations:
                return self.locations[path]
            if not path:
                return self.file, None
            path = path[:-1]

    def line(self, path: tuple) -> int | None:
        return self.where(path)[1]

    def error(self, path: tuple, message: str) -> ScenarioError:
        """A ScenarioError located at ``path``."""
        file, line = self.where(path)
        return ScenarioError(message, file=file, line=line, key=format_key(tuple(path)) or None)

    def replace(self, path: tuple, file: str, line: int | None) -> None:
        """Forget the locations under ``path`` and record ``path`` as coming from ``file``."""
        path = tuple(path)
        n = len(path)
        for p in [p for p in self.locations if p[:n] == path]:
            del self.locations[p]
        self.locations[path] = (file, line)


def parse_yaml(text: str, file: str = "<string>") -> tuple[Any, SourceMap]:
    """Parse YAML text into plain Python data and its :class:`SourceMap`."""
    source = SourceMap(file=file)
    loader = ScenarioLoader(text)
    try:
        node = loader.get_single_node()
        if node is not None:
            source.locations[()] = (file, node.start_mark.line + 1)
        data = _construct(loader, node, (), source, file) if node is not None else None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        problem = exc.problem or str(exc)
        if exc.context:
            problem = f"{exc.context}, {problem}"
        if exc.context_mark is not None and exc.problem_mark is not None and \
                exc.context_mark.line != exc.problem_mark.line:
            problem += f" (the construct started on line {exc.context_mark.line + 1})"
        raise ScenarioError(f"malformed YAML: {problem}", file=file, line=line) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"malformed YAML: {exc}", file=file) from None
    finally:
        loader.dispose()
    return data, source


def load_yaml_file(path: str | Path) -> tuple[Any, SourceMap]:
    """Read and parse a YAML file; a missing or unreadable file is a ScenarioError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError("scenario file not found", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot read scenario file: {exc}", file=str(path)) from None
    return parse_yaml(text, str(path))


def _construct(loader: yaml.SafeLoader, node: yaml.Node, path: tuple, source: SourceMap,
               file: str) -> Any:
    if isinstance(node, yaml.MappingNode):
        loader.flatten_mapping(node)  # resolve '<<' merge keys
        out: dict = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            if isinstance(key, (list, dict)) or key is None:
                raise ScenarioError(f"mapping keys must be plain names, got {key!r}", file=file,
                                    line=line, key=format_key(path) or None)
            if isinstance(key, bool) or not isinstance(key, str):
                key = str(key) if not isinstance(key, bool) else ("true" if key else "false")
            if key in out:
                raise ScenarioError(f"duplicate key '{key}' (first written on line "
                                    f"{source.line(path + (key,))})", file=file, line=line,
                                    key=format_key(path + (key,)))
            source.locations[path + (key,)] = (file, line)
            out[key] = _construct(loader, value_node, path + (key,), source, file)
        return out
    if isinstance(node, yaml.SequenceNode):
        items = []
        for i, item_node in enumerate(node.value):
            source.locations[path + (i,)] = (file, item_node.start_mark.line + 1)
            items.append(_construct(loader, item_node, path + (i,), source, file))
        return items
    return loader.construct_object(node, deep=True)


def parse_value(text: str) -> Any:
    """Parse one YAML value (as ``yaml.safe_load`` does, plus YAML 1.2 floats such as 1e8)."""
    return yaml.load(text, Loader=ScenarioLoader)
