from tdem.cli import main

raise SystemExit(main())
