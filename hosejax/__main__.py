import sys

from hosejax.cli import main

sys.exit(main())
