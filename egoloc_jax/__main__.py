import sys

from egoloc_jax.cli import main

sys.exit(main())
