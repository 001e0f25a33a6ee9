"""``python -m smismo`` runs the command line."""

from smismo.cli import main

raise SystemExit(main())
