"""``python -m dsl``: rewrite docs/scenario-reference.md (``--check``: compare only; ``--json``:
print the JSON Schema)."""

from .schemadoc import main

raise SystemExit(main())
