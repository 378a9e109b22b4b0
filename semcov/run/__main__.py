"""python -m semcov.run world.yaml [options]: the run command (`semcov.run.main`)."""

import sys

from semcov.run import main

if __name__ == "__main__":
    sys.exit(main())
