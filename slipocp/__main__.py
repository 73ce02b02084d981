from slipocp.cli import main

raise SystemExit(main())
