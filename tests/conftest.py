"""Session-wide test settings."""

import os
import tempfile

# Commands run in-process (egoloc_jax.cli.main) turn on JAX's persistent compilation cache; in the
# tests it goes to a temporary folder, never to the user's ~/.cache.
os.environ.setdefault("EGOLOC_JAX_CACHE", tempfile.mkdtemp(prefix="egoloc-test-xla-"))
