"""``python -m app.cli``: the ``loopbend`` command line."""

from app.cli import main

raise SystemExit(main())
