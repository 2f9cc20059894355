"""`python -m lwail`: the `lwail` command."""

import sys

from lwail.cli import main

sys.exit(main())
