"""`python -m host_ai.planning`: the planner service (same as the `host-ai-planner` script)."""

import sys

from host_ai.planning.service import main

sys.exit(main())
