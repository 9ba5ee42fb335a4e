"""``python -m splineopt``: the same command line as the ``splineopt`` script."""

from .cli import main

raise SystemExit(main())
