"""``python -m fuzzynav``: the ``fuzzynav`` command."""

from fuzzynav.cli import main

raise SystemExit(main())
