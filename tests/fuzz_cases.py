"""Generated bad (and good) input for the fuzz suite (tests/test_bad_input_fuzz.py) and its longer
run (benchmarks/fuzz_inputs.py): hypothesis strategies for scenario files, ``--set`` values,
measurement CSVs, sweep files and plugin files, and the one property they are all held to (plugin files go through `tdem validate`, which loads them).

The property (:func:`check_cli`): the command exits 0, or exits 2 with one paragraph on stderr
(one ``tdem: error:`` line) that names the file (or ``--set``) and a line or a key; it never
raises (a traceback), never runs past a time limit (a hang), never allocates more than a memory
limit, and a refused ``tdem run`` leaves nothing in its output folder. Every case carries a
``kind`` label; :data:`KINDS` counts the kinds tried (the benchmark prints them).
"""

from __future__ import annotations

import contextlib
import copy
import io
import re
import signal
import string
import tracemalloc
from collections import Counter
from pathlib import Path

import yaml
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
TIME_LIMIT_S = 20
"""Wall-clock limit of one case [s] (the slowest valid case takes well under a second)."""
MEMORY_LIMIT_B = 300_000_000
"""Python allocations one case may make at its peak [bytes]."""

KINDS: Counter = Counter()
"""How many cases of each kind were tried in this process."""
OUTCOMES: Counter = Counter()
"""(input family, exit code) of the commands checked in this process."""

BASES = {
    "incline": (SCENARIOS / "verification" / "normal_impact.yaml").read_text(),
    "highwall": (SCENARIOS / "highwall_rockfall.yaml").read_text(),
    "drapery": (SCENARIOS / "verification" / "drapery_small.yaml").read_text(),
    "box": (SCENARIOS / "verification" / "incline_box.yaml").read_text(),
}


def count(kind: str) -> None:
    """Count one case of ``kind`` in KINDS; a case of several edits (``family:tree:a+b``)
    counts once for each edit it made (``family:tree:a``, ``family:tree:b``)."""
    head, _, ops = kind.rpartition(":")
    for op in ops.split("+"):
        KINDS[f"{head}:{op}" if head else op] += 1


class Hang(Exception):
    """A case ran past TIME_LIMIT_S."""


class Finding(AssertionError):
    """A case broke the property (the message says how, with the input)."""


# --- running one case ------------------------------------------------------------------------

@contextlib.contextmanager
def _time_limit(seconds: int):
    def _alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def call_cli(argv: list[str]) -> tuple[int, str, float]:
    """Run ``tdem ARGV`` in this process: (exit code, stderr, peak Python memory [bytes]).
    Raises Hang past TIME_LIMIT_S; any exception from the command propagates (a traceback)."""
    from tdem.app.cli import main

    err, out = io.StringIO(), io.StringIO()
    tracemalloc.start()
    try:
        with _time_limit(TIME_LIMIT_S), contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse usage errors
                code = exc.code
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return int(code if code is not None else 0), err.getvalue(), peak


def check_cli(argv: list[str], files: tuple[str, ...], what: str, out_dir: Path | None = None,
              overrides: tuple[str, ...] = ()) -> int:
    """The property for one command line: exit 0, or exit 2 with one located paragraph naming one
    of ``files`` and a line or key (or ``--set`` and a key, or the override it could not read,
    one of ``overrides``); no traceback, hang or memory blow-up; a refused run writes nothing
    into ``out_dir``. Returns the exit code; raises Finding."""
    try:
        code, err, peak = call_cli(argv)
    except Hang as exc:
        raise Finding(f"hang: {exc}; {what}") from None
    except Exception as exc:  # noqa: BLE001 - a traceback is what we hunt
        raise Finding(f"traceback {type(exc).__name__}: {exc}; {what}") from exc
    if peak > MEMORY_LIMIT_B:
        raise Finding(f"{peak / 1e6:.0f} MB of memory; {what}")
    OUTCOMES[(what.split(":", 1)[0], code)] += 1
    if code not in (0, 2):
        raise Finding(f"exit code {code}, stderr {err!r}; {what}")
    if code == 2:
        errors = [line for line in err.splitlines() if line.startswith("tdem: error:")]
        if len(errors) != 1:
            raise Finding(f"{len(errors)} error paragraphs in {err!r}; {what}")
        message = errors[0]
        if not any(str(f) in message for f in files) and "--set" not in message:
            raise Finding(f"the error names no file: {message!r}; {what}")
        quoted = any(f"'{o}'" in message for o in overrides) and "--set" in message
        if not (re.search(r"line \d+|key '|:\d+:", message) or quoted):
            raise Finding(f"the error names no line or key: {message!r}; {what}")
        if "Traceback" in err:
            raise Finding(f"a traceback on stderr: {err!r}; {what}")
        if out_dir is not None and out_dir.exists() and any(out_dir.iterdir()):
            raise Finding(f"refused, yet wrote {sorted(p.name for p in out_dir.iterdir())}; {what}")
    return code


def _guarded(call, what: str):
    """call() under the time and memory limits; Finding for a hang, a blow-up or an exception
    that is not ``expected`` (returned as (result, exception))."""
    tracemalloc.start()
    try:
        with _time_limit(TIME_LIMIT_S):
            try:
                return call(), None, tracemalloc.get_traced_memory()[1]
            except Hang:
                raise
            except Exception as exc:  # noqa: BLE001 - sorted by the caller
                return None, exc, tracemalloc.get_traced_memory()[1]
    except Hang as exc:
        raise Finding(f"hang: {exc}; {what}") from None
    finally:
        tracemalloc.stop()


def _one_paragraph(message: str, path: Path, what: str) -> None:
    if "\n" in message.strip():
        raise Finding(f"more than one paragraph: {message!r}; {what}")
    if str(path) not in message:
        raise Finding(f"the error names no file: {message!r}; {what}")


def check_measurement(path: Path, what: str) -> None:
    """The property for a measurement CSV read as ``tdem compare`` reads it (for the incline
    base's body 'ball' released at (0.3, 0.3, 0.5) m): a Measurement, or a MeasurementError of
    one paragraph that starts with the file."""
    import numpy as np

    from tdem.app.measurement import MeasurementError, load

    _, exc, peak = _guarded(lambda: load(path, bodies=["ball"],
                                         release={"ball": np.array([0.3, 0.3, 0.5])}), what)
    if peak > MEMORY_LIMIT_B:
        raise Finding(f"{peak / 1e6:.0f} MB of memory; {what}")
    OUTCOMES[("csv", 0 if exc is None else 2)] += 1
    if exc is None:
        return
    if not isinstance(exc, MeasurementError):
        raise Finding(f"traceback {type(exc).__name__}: {exc}; {what}") from exc
    _one_paragraph(str(exc), path, what)
    if not str(exc).startswith(str(path)):
        raise Finding(f"the error does not start with the file: {exc}; {what}")


# --- values ----------------------------------------------------------------------------------

EXTREME_NUMBERS = [0, -0.0, 1, -1, 1e-320, 5e-324, 1e-300, 1e-12, 1e-6, 1e6, 1e12, 1e13, 1e15,
                   1e100, 1e154, 1e308, -1e308, 1.7976931348623157e308, 2 ** 53 + 1, 2 ** 63,
                   10 ** 30, float("inf"), float("-inf"), float("nan")]

numbers = st.one_of(st.sampled_from(EXTREME_NUMBERS), st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=-10 ** 20, max_value=10 ** 20))
texts = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=12)
scalars = st.one_of(numbers, texts, st.booleans(), st.none())
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(st.text(string.ascii_letters + "_-.", min_size=1, max_size=8),
                                                 inner, max_size=4)), max_leaves=12)
"""Any YAML value: scalars (extreme numbers among them), lists and mappings of them."""

YAML_SNIPPETS = [
    "", "null", "~", "[]", "{}", "[1, 2]", "[0, 0, 1e308]", "[nan, 0, 0]", "1e999", "-1e999", ".inf",
    ".nan", "0x10", "0o17", "1_000", "'1e3'", "yes", "no", "on", "2024-01-01", "12:30:00",
    "!!python/object/apply:os.system ['true']", "!!python/tuple [1, 2, 3]", "!!binary aGk=",
    "!!set {a}", "!custom x", "&a [1, 2]", "*undefined", "[[[[[[[[[[[[1]]]]]]]]]]]]", "{a: {b: {c: 1}}}",
    "'unterminated", "[1, 2", "{a: 1", "a: b: c", "- 1\n- 2", "\t1", "\x00", "\u202e", "9" * 5000,
    "[" * 300 + "]" * 300, "\"\\ud800\"", "{kind: sphere, radius: 1e-300}", "{dt: 1e-300}",
    "{dt: 0}", "{safety: 1e-12}",
]
"""YAML texts for a value: edge cases of the YAML language itself."""

yaml_value_text = st.one_of(st.sampled_from(YAML_SNIPPETS),
                            values.map(lambda v: yaml.safe_dump(v, default_flow_style=True).strip()
                                       .removesuffix("...").strip()))


# --- scenario trees --------------------------------------------------------------------------

def tree_paths(tree, prefix: tuple = ()) -> list[tuple]:
    """Every path in a loaded YAML tree, inner nodes and leaves."""
    out = [prefix] if prefix else []
    if isinstance(tree, dict):
        for k, v in tree.items():
            out += tree_paths(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += tree_paths(v, prefix + (i,))
    return out


def _parent(tree, path):
    cur = tree
    for p in path[:-1]:
        cur = cur[p]
    return cur


@st.composite
def mutated_tree(draw, base: dict):
    """(kind, tree): ``base`` with one to three edits: a value replaced, a key deleted, an
    unknown or misspelt key added, a list emptied or grown."""
    tree = copy.deepcopy(base)
    kinds = []
    for _ in range(draw(st.integers(1, 3))):
        paths = tree_paths(tree)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(tree, path)
        op = draw(st.sampled_from(["replace", "replace", "replace", "extreme", "delete", "add_key",
                                   "typo", "grow", "null"]))
        key = path[-1]
        if op == "replace":
            parent[key] = draw(values)
        elif op == "extreme":
            parent[key] = draw(st.sampled_from(EXTREME_NUMBERS))
        elif op == "null":
            parent[key] = None
        elif op == "delete":
            parent.pop(key) if isinstance(parent, dict) else parent.pop(key)
        elif op == "add_key" and isinstance(parent, dict):
            parent[draw(st.text(string.ascii_lowercase + "_", min_size=1, max_size=10))] = draw(values)
        elif op == "typo" and isinstance(parent, dict) and isinstance(key, str) and len(key) > 1:
            i = draw(st.integers(0, len(key) - 1))
            new = key[:i] + key[i + 1:]
            if new and new not in parent:
                parent[new] = parent.pop(key)
        elif op == "grow" and isinstance(parent[key], list):
            parent[key] = parent[key] + [draw(values)]
        kinds.append(op)
    return "tree:" + "+".join(sorted(set(kinds)) or ["none"]), tree


@st.composite
def mutated_text(draw, text: str):
    """(kind, text): ``text`` with a character-level edit: a YAML snippet put in place of a value,
    characters inserted or deleted, truncated, a line repeated or its indentation changed."""
    lines = text.splitlines()
    op = draw(st.sampled_from(["snippet", "insert", "delete", "truncate", "repeat_line", "indent",
                               "tag", "anchor"]))
    if op == "snippet":
        candidates = [i for i, line in enumerate(lines) if re.search(r":\s+\S", line)
                      and not line.lstrip().startswith("#")]
        i = draw(st.sampled_from(candidates))
        head = lines[i].split(":", 1)[0]
        lines[i] = f"{head}: {draw(st.sampled_from(YAML_SNIPPETS))}"
    elif op == "insert":
        pos = draw(st.integers(0, len(text)))
        text = text[:pos] + draw(st.text(min_size=1, max_size=4)) + text[pos:]
        return "text:insert", text
    elif op == "delete":
        a = draw(st.integers(0, len(text) - 1))
        text = text[:a] + text[a + draw(st.integers(1, 6)):]
        return "text:delete", text
    elif op == "truncate":
        return "text:truncate", text[:draw(st.integers(0, len(text)))]
    elif op == "repeat_line":
        i = draw(st.integers(0, len(lines) - 1))
        lines.insert(i, lines[i])
    elif op == "indent":
        i = draw(st.integers(0, len(lines) - 1))
        lines[i] = draw(st.sampled_from([" ", "  ", "\t", ""])) + lines[i].lstrip()
    elif op == "tag":
        candidates = [i for i, line in enumerate(lines) if re.search(r":\s+[\[{\w]", line)
                      and not line.lstrip().startswith("#")]
        i = draw(st.sampled_from(candidates))
        head, tail = lines[i].split(":", 1)
        tag = draw(st.sampled_from(["!!python/tuple", "!!python/object:os.system", "!!set", "!!omap",
                                    "!!binary", "!foo", "!!str", "!!float", "!!map"]))
        lines[i] = f"{head}: {tag} {tail.strip()}"
    elif op == "anchor":
        lines.append("bomb: &b0 [x, x, x, x, x, x, x, x]")
        for k in range(1, draw(st.integers(1, 8))):
            lines.append(f"bomb{k}: &b{k} [" + ", ".join([f"*b{k - 1}"] * 8) + "]")
    return f"text:{op}", "\n".join(lines) + "\n"


@st.composite
def scenario_texts(draw):
    """(kind, YAML text) of a scenario: a shipped base edited as a tree or as text."""
    name = draw(st.sampled_from(sorted(BASES)))
    text = BASES[name]
    if draw(st.booleans()):
        kind, tree = draw(mutated_tree(yaml.safe_load(text)))
        try:
            text = yaml.safe_dump(tree, allow_unicode=True)
        except yaml.YAMLError:
            text = str(tree)
    else:
        kind, text = draw(mutated_text(text))
    return f"scenario:{kind}", text


@st.composite
def set_overrides(draw):
    """(kind, base scenario name, --set strings): paths from the schema (list items by index,
    map entries by a name the base has) with YAML values, and malformed overrides."""
    from dsl.schema import iter_key_paths

    name = draw(st.sampled_from(sorted(BASES)))
    paths = iter_key_paths()
    out = []
    kinds = []
    for _ in range(draw(st.integers(1, 3))):
        form = draw(st.sampled_from(["schema", "schema", "schema", "malformed"]))
        if form == "schema":
            p = draw(st.sampled_from(paths))
            p = p.replace("[]", ".0").replace("<material name>", "rock").replace("<group name>", "block")
            p = p.replace("<groupA-groupB>", draw(st.sampled_from(["block-slope", "ball-floor", "a-b"])))
            p = re.sub(r"<[^>]+>", draw(st.sampled_from(["x", "k", "0"])), p)
            out.append(f"{p}={draw(yaml_value_text)}")
        else:
            out.append(draw(st.sampled_from(["=1", "novalue", "a..b=1", "blocks.99.mass=1",
                                             "blocks.x.mass=1", "duration.x=1", "[0]=1", " = ",
                                             "blocks[0]shape=1", "blocks.0.release.position.7=1"])))
        kinds.append(form)
    return "set:" + "+".join(sorted(set(kinds))), name, out


# --- measurement CSVs ------------------------------------------------------------------------

GOOD_CSV = "t,body,x,y,z\n" + "".join(f"{0.1 * k:.1f},ball,0.3,0.3,{0.5 - 0.05 * k * k:.4f}\n"
                                      for k in range(6))


@st.composite
def measurement_csvs(draw):
    """(kind, CSV text) of a measured track: the good track with a header, unit, number, time or
    body edited, rows shuffled or cut, or random bytes."""
    lines = GOOD_CSV.splitlines()
    op = draw(st.sampled_from(["header", "unit", "cell", "swap_rows", "cut", "drop_column", "bytes",
                               "dup_column", "comment", "none"]))
    if op == "header":
        lines[0] = draw(st.sampled_from(["t,body,x,y", "time,body,x,y,z", "t,body,x,y,z,vx",
                                         "t,body,x,y,z,vx,vy,vz", "", ",,,,", "t;body;x;y;z"]))
    elif op == "unit":
        unit = draw(st.sampled_from(["ms", "mm", "km", "", "s]", "[", "m/s", "parsec"]))
        lines[0] = lines[0].replace("x", f"x[{unit}]", 1) if draw(st.booleans()) else \
            lines[0].replace("t", f"t[{unit}]", 1)
    elif op == "cell":
        r = draw(st.integers(1, len(lines) - 1))
        cells = lines[r].split(",")
        c = draw(st.integers(0, len(cells) - 1))
        cells[c] = draw(st.one_of(st.sampled_from(["nan", "inf", "-inf", "", "1e308", "x", "1,2",
                                                   "ghost", "1e-320", "0x1"]), texts.map(
                                                       lambda t: t.replace("\n", " ").replace(",", ";"))))
        lines[r] = ",".join(cells)
    elif op == "swap_rows" and len(lines) > 3:
        lines[2], lines[3] = lines[3], lines[2]
    elif op == "cut":
        lines = lines[:draw(st.integers(0, len(lines) - 1))]
    elif op == "drop_column":
        lines = [",".join(line.split(",")[:-1]) for line in lines]
    elif op == "bytes":
        return "csv:bytes", draw(st.binary(max_size=200)).decode("latin-1")
    elif op == "dup_column":
        lines = [line + "," + line.split(",")[2] for line in lines]
    elif op == "comment":
        lines.insert(draw(st.integers(0, len(lines))), "# " + draw(texts))
    return f"csv:{op}", "\n".join(lines) + "\n"


# --- sweep files -----------------------------------------------------------------------------

GOOD_SWEEP = {
    "sweep": "fuzz",
    "scenario": "base.yaml",
    "method": "grid",
    "vary": [{"key": "blocks.0.release.velocity.0", "values": [0.0, 0.5]},
             {"key": "blocks.0.shape.radius", "name": "r", "values": [0.1, 0.12]}],
}


@st.composite
def sweep_texts(draw):
    """(kind, YAML text) of a sweep file over the incline base (saved as base.yaml beside it)."""
    if draw(st.booleans()):
        kind, tree = draw(mutated_tree(GOOD_SWEEP))
        extra = draw(st.sampled_from([{}, {"method": "monte_carlo", "samples": 3},
                                      {"method": "latin_hypercube", "samples": 10 ** 12},
                                      {"replicates": -1}, {"batch": 0}, {"set": ["duration=1e308"]},
                                      {"scenario": "missing.yaml"}, {"scenario": "."}]))
        tree = {**tree, **extra} if isinstance(tree, dict) else tree
        return f"sweep:{kind}", yaml.safe_dump(tree, allow_unicode=True)
    kind, text = draw(mutated_text(yaml.safe_dump(GOOD_SWEEP, sort_keys=False)))
    return f"sweep:{kind}", text


# --- plugin files ----------------------------------------------------------------------------

PLUGIN = '''\
import taichi as ti

import tdem.effects as fx
from tdem.effects.base import Effect
from tdem.math3d import vec3


@fx.register
@ti.data_oriented
class {cls}(Effect):
    name = "{name}"
    doc = "Linear air resistance."
    params = {{"k": fx.Param("1/s", {default}, 0.0, 2.0, "Resistance per unit mass.")}}
    fit = ("k",)

    @ti.func
    def body_force(self, b, time):
        return -self.k[None] * self.world.body_mass[b] * self.world.body_vel[b], vec3(0.0, 0.0, 0.0)
'''


@st.composite
def plugin_files(draw):
    """(kind, plugin source, params given in the scenario): a working plugin, or one broken the
    ways users break them (syntax, an exception on import, nothing registered, bad Param,
    missing hook), with parameters unknown, out of bounds or of the wrong type."""
    n = draw(st.integers(0, 10 ** 9))
    src = PLUGIN.format(cls=f"Drag{n}", name=f"drag_{n}", default="0.0")
    op = draw(st.sampled_from(["ok", "syntax", "raise", "no_register", "bad_param", "no_hook",
                               "bad_default", "truncate"]))
    if op == "syntax":
        lines = src.splitlines()
        i = draw(st.integers(0, len(lines) - 1))
        lines[i] = lines[i] + draw(st.sampled_from(["(", ":", " def", "'"]))
        src = "\n".join(lines)
    elif op == "raise":
        src = src + "\nraise RuntimeError('broken on purpose')\n"
    elif op == "no_register":
        src = src.replace("@fx.register\n", "")
    elif op == "bad_param":
        src = src.replace('fx.Param("1/s", 0.0, 0.0, 2.0, "Resistance per unit mass.")', "0.5")
    elif op == "no_hook":
        src = src[:src.index("    @ti.func")]
    elif op == "bad_default":
        src = src.replace("fx.Param(\"1/s\", 0.0", "fx.Param(\"1/s\", 5.0")
    elif op == "truncate":
        src = src[:draw(st.integers(0, len(src)))]
    params = draw(st.sampled_from([{}, {"k": 0.5}, {"k": 2.5}, {"k": -1}, {"k": "fast"}, {"q": 1},
                                   {"k": 1e308}]))
    return f"plugin:{op}", src, params
