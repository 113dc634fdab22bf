"""``python -m fttestbed``: the command-line interface (see fttestbed.cli)."""

from .cli.main import main

raise SystemExit(main())
