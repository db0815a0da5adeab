"""YAML loading that remembers where every key came from.

The document is composed into PyYAML nodes and walked by hand, so each mapping key and each list
item gets its 1-based source line, stored by path tuple (``('blocks', 0, 'shape', 'radius')``).
Numbers such as ``1.0e8`` or ``1e8`` (valid YAML 1.2 floats that PyYAML's YAML 1.1 resolver reads as
strings) are read as floats. Duplicate keys are errors.

Only plain YAML is accepted: mappings, lists, strings, numbers, booleans and null (a date is read
as its text). Any other tag (``!!python/...``, ``!!binary``, ``!!set``, ``!custom``) on a scalar,
list or mapping is refused, and so is a document larger than :data:`MAX_DOCUMENT_BYTES`, one whose
aliases (``*name``) repeat more than :data:`MAX_ALIAS_VALUES` values or that holds more than
:data:`MAX_VALUES` values in all, or one nested deeper than :data:`MAX_DEPTH` - each before it
costs more than a moment or more memory than its size.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import Composer

from .errors import ScenarioError, format_key


MAX_DOCUMENT_BYTES = 1_000_000
"""Largest YAML document read [bytes] (scenarios and sweeps are a few kB; large geometry belongs in
mesh or raster files, which have no such limit)."""
MAX_VALUES = 200_000
"""Most values (mappings, lists and scalars, aliases expanded) one document may hold."""
MAX_ALIAS_VALUES = 10_000
"""Most values that aliases (``*name``) may repeat in one document (a "billion laughs" bomb of
nested aliases would otherwise expand without bound)."""
MAX_DEPTH = 100
"""Deepest nesting of mappings and lists."""

_PLAIN_SCALAR_TAGS = {"tag:yaml.org,2002:" + t for t in ("str", "int", "float", "bool", "null")}
_TIMESTAMP = "tag:yaml.org,2002:timestamp"
_MAP, _SEQ = "tag:yaml.org,2002:map", "tag:yaml.org,2002:seq"

if getattr(yaml, "__with_libyaml__", False):
    class _Base(Composer, yaml.CSafeLoader):
        """libyaml's parser (4x faster) under PyYAML's Python composer: libyaml's own composer
        recurses in C and crashes the process on a deeply nested document, the Python one raises
        RecursionError."""

        def __init__(self, stream):
            yaml.CSafeLoader.__init__(self, stream)
            Composer.__init__(self)
else:  # pragma: no cover - PyYAML without libyaml
    _Base = yaml.SafeLoader


class ScenarioLoader(_Base):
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


def _too_large(size: int, file: str) -> ScenarioError:
    return ScenarioError(f"the document is {size / 1e6:.3g} MB, more than the {MAX_DOCUMENT_BYTES / 1e6:g} "
                         "MB a scenario or sweep file may be; put large geometry in a mesh "
                         "(slope.mesh) or raster (slope.grid) file", file=file)


@dataclass
class _Budget:
    """Values constructed so far, and how many of them an alias repeated."""

    values: int = 0
    aliased: int = 0
    seen: set = field(default_factory=set)


def parse_yaml(text: str, file: str = "<string>") -> tuple[Any, SourceMap]:
    """Parse YAML text into plain Python data and its :class:`SourceMap` (see the module's limits)."""
    if len(text) > MAX_DOCUMENT_BYTES:
        raise _too_large(len(text.encode("utf-8", "replace")), file)
    source = SourceMap(file=file)
    loader = ScenarioLoader(text)
    try:
        node = loader.get_single_node()
        if node is not None:
            source.locations[()] = (file, node.start_mark.line + 1)
        data = _construct(loader, node, (), source, file, _Budget(), False) \
            if node is not None else None
    except RecursionError:
        raise ScenarioError(f"the document is nested more than {MAX_DEPTH} levels deep",
                            file=file) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        problem = exc.problem or str(exc)
        if exc.context:
            problem = f"{exc.context}, {problem}"
        if exc.context_mark is not None and exc.problem_mark is not None and \
                exc.context_mark.line != exc.problem_mark.line:
            problem += f" (the construct started on line {exc.context_mark.line + 1})"
        where = f" at column {mark.column + 1}" if mark is not None else ""  # (a tab's column, say)
        raise ScenarioError(f"malformed YAML{where}: {problem}", file=file, line=line) from None
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow: locate it
        line = text.count("\n", 0, exc.position) + 1
        what = f"character #x{exc.character:04x}" if isinstance(exc.character, int) else \
            f"byte #x{exc.character[0]:02x}" if exc.character else "character"
        raise ScenarioError(f"malformed YAML: unacceptable {what} (column "
                            f"{exc.position - text.rfind(chr(10), 0, exc.position)}): {exc.reason}",
                            file=file, line=line) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"malformed YAML: {exc}", file=file) from None
    finally:
        loader.dispose()
    return data, source


def load_yaml_file(path: str | Path) -> tuple[Any, SourceMap]:
    """Read and parse a YAML file; a missing or unreadable file is a ScenarioError."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_DOCUMENT_BYTES and path.is_file():
            raise _too_large(size, str(path))
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError("scenario file not found", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot read scenario file: {exc}", file=str(path)) from None
    return parse_yaml(text, str(path))


def _construct(loader: yaml.SafeLoader, node: yaml.Node, path: tuple, source: SourceMap,
               file: str, budget: _Budget, aliased: bool) -> Any:
    """Plain data of ``node``; ``aliased``: the node is reached again through an alias."""
    line = node.start_mark.line + 1

    def error(message: str) -> ScenarioError:
        return ScenarioError(message, file=file, line=line, key=format_key(path) or None)

    if len(path) > MAX_DEPTH:
        raise ScenarioError(f"the document is nested more than {MAX_DEPTH} levels deep", file=file,
                            line=line, key=format_key(path[:3]) + "..." if path[:3] else None)
    budget.values += 1
    aliased = aliased or id(node) in budget.seen
    budget.seen.add(id(node))
    if aliased:
        budget.aliased += 1
        if budget.aliased > MAX_ALIAS_VALUES:
            raise error(f"aliases (*name) repeat more than {MAX_ALIAS_VALUES} values; a scenario "
                        "needs only a few (write the values out, or use fewer nested aliases)")
    if budget.values > MAX_VALUES:
        raise error(f"the document holds more than {MAX_VALUES} values; put large geometry in a "
                    "mesh (slope.mesh) or raster (slope.grid) file")
    _check_tag(node, error)
    if isinstance(node, yaml.MappingNode):
        loader.flatten_mapping(node)  # resolve '<<' merge keys
        out: dict = {}
        for key_node, value_node in node.value:
            line = key_node.start_mark.line + 1
            _check_tag(key_node, error)
            key = _scalar(loader, key_node, error) if isinstance(key_node, yaml.ScalarNode) else None
            if isinstance(key, (list, dict)) or key is None:
                shown = key if isinstance(key_node, yaml.ScalarNode) else "a list or mapping"
                raise ScenarioError(f"mapping keys must be plain names, got {shown!r}"
                                    if isinstance(key_node, yaml.ScalarNode) else
                                    f"mapping keys must be plain names, got {shown}", file=file,
                                    line=line, key=format_key(path) or None)
            if isinstance(key, bool) or not isinstance(key, str):
                key = str(key) if not isinstance(key, bool) else ("true" if key else "false")
            if key in out:
                raise ScenarioError(f"duplicate key '{key}' (first written on line "
                                    f"{source.line(path + (key,))})", file=file, line=line,
                                    key=format_key(path + (key,)))
            source.locations[path + (key,)] = (file, line)
            out[key] = _construct(loader, value_node, path + (key,), source, file, budget, aliased)
        return out
    if isinstance(node, yaml.SequenceNode):
        items = []
        for i, item_node in enumerate(node.value):
            source.locations[path + (i,)] = (file, item_node.start_mark.line + 1)
            items.append(_construct(loader, item_node, path + (i,), source, file, budget, aliased))
        return items
    if node.tag == _TIMESTAMP:
        return str(node.value)  # a date is text here (descriptions, names)
    return _scalar(loader, node, error)


def _scalar(loader: yaml.SafeLoader, node: yaml.ScalarNode, error) -> Any:
    try:
        return loader.construct_object(node, deep=True)
    except (ValueError, OverflowError) as exc:  # e.g. an integer of 5000 digits
        raise error(f"cannot read the value '{str(node.value)[:40]}': {exc}") from None


def _check_tag(node: yaml.Node, error) -> None:
    """Refuse any tag that is not plain YAML (the tags the resolver gives untagged values)."""
    if isinstance(node, yaml.MappingNode):
        ok = node.tag == _MAP
    elif isinstance(node, yaml.SequenceNode):
        ok = node.tag == _SEQ
    else:
        ok = node.tag in _PLAIN_SCALAR_TAGS or node.tag == _TIMESTAMP
    if not ok:
        what = {yaml.MappingNode: "a mapping", yaml.SequenceNode: "a list"}.get(type(node), "a scalar value")
        raise error(f"the tag '{_short_tag(node.tag)}' on {what} is not allowed: scenario and sweep "
                    "files are plain YAML (mappings, lists, strings, numbers, true/false, null)")


def _short_tag(tag: str) -> str:
    return "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag


def parse_value(text: str, file: str = "<string>") -> Any:
    """Parse one YAML value (as ``yaml.safe_load`` does, plus YAML 1.2 floats such as 1e8), with
    the limits and the plain-YAML rule of :func:`parse_yaml`; raises ScenarioError."""
    return parse_yaml(text, file)[0]
