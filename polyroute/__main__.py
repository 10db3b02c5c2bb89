"""``python -m polyroute`` runs the command line."""

from polyroute.cli import main

raise SystemExit(main())
