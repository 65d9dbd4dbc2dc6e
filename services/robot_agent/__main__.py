from services.robot_agent.service import main

raise SystemExit(main())
