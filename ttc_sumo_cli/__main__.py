import sys

from ttc_sumo_cli.main import main

sys.exit(main())
