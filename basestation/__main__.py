"""`python -m basestation` is the `basestation` command."""

import sys

from basestation.cli import main

sys.exit(main())
