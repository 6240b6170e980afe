"""``python -m tentacle_sim``: the same command line as ``tentacle-sim``."""

import sys

from tentacle_sim.cli import main

if __name__ == "__main__":
    sys.exit(main())
