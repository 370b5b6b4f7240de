"""``python -m workbench`` is the ``fieldtrack`` command."""

from workbench.cli import main

raise SystemExit(main())
