from tdem.app.cli import main

raise SystemExit(main())
