"""`python -m sim` is the `mrl-sim` command."""

import sys

from sim.cli import main

sys.exit(main())
