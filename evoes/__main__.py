"""``python -m evoes``: the ``evoes`` command."""

from evoes.cli import main

raise SystemExit(main())
