from events.migrations import main

raise SystemExit(main())
