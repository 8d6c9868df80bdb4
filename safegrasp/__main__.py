"""``python -m safegrasp`` is the ``safegrasp`` command."""
from safegrasp.cli import main

raise SystemExit(main())
