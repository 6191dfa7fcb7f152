from brushgraph.cli import main

raise SystemExit(main())
