from omnitrack.cli import main

raise SystemExit(main())
