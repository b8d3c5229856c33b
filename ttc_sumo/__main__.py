"""``python -m ttc_sumo``: the ``ttc-sumo`` command (an entry script: the package itself never
imports the CLI layer above it)."""

import sys

from ttc_sumo_cli.main import main

sys.exit(main())
