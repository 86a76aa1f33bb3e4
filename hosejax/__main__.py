"""`python -m hosejax`: the `hosejax` command (`hosejax.cli.main`)."""

import sys

from hosejax.cli import main

sys.exit(main())
