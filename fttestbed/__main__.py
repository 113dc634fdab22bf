"""``python -m fttestbed``: the command-line interface (see fttestbed.cli)."""

from .cli import main

raise SystemExit(main())
