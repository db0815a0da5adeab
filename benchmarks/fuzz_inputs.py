"""The fuzz suite of tests/test_bad_input_fuzz.py, longer: SCALE times its examples (default 10),
then a table of the inputs tried per kind and of the commands' exit codes per input family.

    python benchmarks/fuzz_inputs.py [SCALE]

Seeded like the suite (hypothesis derandomize), so a SCALE gives the same inputs on every run;
it prints any finding (the input, and how it broke the property) and exits 1 on one.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]


def main(argv: list[str]) -> int:
    import pytest

    scale = argv[0] if argv else "10"
    os.environ["TDEM_FUZZ_SCALE"] = scale
    import fuzz_cases as fz

    t0 = time.perf_counter()
    code = pytest.main(["-q", "-p", "no:cacheprovider", "-W", "ignore", "--no-header",
                        str(ROOT / "tests" / "test_bad_input_fuzz.py")])
    wall = time.perf_counter() - t0
    total = sum(n for (family, _), n in fz.OUTCOMES.items() if not family.startswith("run of"))
    print(f"\nfuzz_inputs: scale {scale}: {total} inputs ({sum(n for (f, _), n in fz.OUTCOMES.items() if f.startswith('run of'))} "
          f"of them also run) covering {len(fz.KINDS)} kinds of edit in {wall:.0f} s "
          f"({'no finding' if code == 0 else 'FINDINGS above'})")
    print(f"{'kind of edit':<44} {'inputs':>7}")
    for kind, n in sorted(fz.KINDS.items()):
        print(f"{kind:<44} {n:>7}")
    print(f"\n{'family':<12} {'exit 0':>8} {'exit 2':>8} {'other':>8}")
    families = sorted({f for f, _ in fz.OUTCOMES})
    for f in families:
        c0, c2 = fz.OUTCOMES[(f, 0)], fz.OUTCOMES[(f, 2)]
        other = sum(n for (g, c), n in fz.OUTCOMES.items() if g == f and c not in (0, 2))
        print(f"{f:<12} {c0:>8} {c2:>8} {other:>8}")
    return 0 if code == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
