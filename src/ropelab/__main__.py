"""`python -m ropelab` is the `ropelab` command."""

import sys

from ropelab.cli import main

sys.exit(main())
