"""``python -m maglab``: the same as the ``maglab`` command."""

import sys

from maglab.cli.main import main

sys.exit(main())
