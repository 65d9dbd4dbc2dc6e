from services.launcher.up import main

raise SystemExit(main())
