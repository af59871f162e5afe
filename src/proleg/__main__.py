"""``python -m proleg`` is the ``proleg`` command."""

from proleg.shell.cli import main

raise SystemExit(main())
