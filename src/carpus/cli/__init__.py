"""The ``carpus`` command line: parses arguments, calls the library, writes files."""

from carpus.cli.main import main

__all__ = ["main"]
