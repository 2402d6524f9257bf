"""The package version, in a module of its own so that code inside carpus reads it
without importing the package facade."""

__version__ = "0.1.0"
