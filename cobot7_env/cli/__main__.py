"""``python -m cobot7_env.cli``: the ``cobot7`` command."""

from .app import main

raise SystemExit(main())
