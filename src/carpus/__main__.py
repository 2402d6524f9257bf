"""``python -m carpus`` runs the CLI."""

from carpus.cli.main import run

run()
