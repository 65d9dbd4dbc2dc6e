from services.central_mpc.service import main

raise SystemExit(main())
