"""``carpus`` commands. Every user error prints one line and exits with code 2."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from carpus.errors import CarpusError

__all__ = ["app", "main", "run"]

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="carpus: musculoskeletal modelling of the human wrist.",
)

#: The numerical libraries whose versions ``carpus --version`` prints.
VERSION_PACKAGES = ("numpy", "scipy", "numba", "proxsuite", "clarabel", "osqp", "matplotlib",
                    "plotly", "pydantic", "lxml", "typer", "opensim", "mujoco")


def version_lines() -> list[str]:
    """``carpus X`` and then ``  package version`` for each of :data:`VERSION_PACKAGES`
    (``not installed`` where absent), from the installed distributions' metadata."""
    from importlib import metadata

    from carpus._version import __version__

    lines = [f"carpus {__version__}"]
    for name in VERSION_PACKAGES:
        try:
            lines.append(f"  {name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            lines.append(f"  {name} not installed")
    return lines


def _print_version(value: bool) -> None:
    if value:
        for line in version_lines():
            print(line)
        raise typer.Exit(0)


@app.callback()
def _root(version: Annotated[bool, typer.Option(
        "--version", help="Print carpus's version and its numerical dependencies', then exit.",
        callback=_print_version, is_eager=True)] = False) -> None:
    """carpus: musculoskeletal modelling of the human wrist."""


#: The CLI, built from this one table: the command modules under carpus.cli, each with
#: ``register(app)``, in the order ``carpus --help`` lists their commands. A module that
#: fails to import is an error (``carpus --help`` fails, naming it), never a command that
#: silently disappears.
COMMAND_MODULES = ("basics", "static_opt", "tremor", "simulate", "emg", "hdemg", "osim", "study",
                   "view", "report")


def _register_workflows() -> None:
    import importlib

    for module in COMMAND_MODULES:
        try:
            loaded = importlib.import_module(f"carpus.cli.{module}")
        except ImportError as exc:
            raise ImportError(f"carpus: the command module carpus.cli.{module} failed to import "
                              f"({exc}); every module of COMMAND_MODULES in {__name__} must "
                              "import") from exc
        loaded.register(app)


_register_workflows()


def main(argv: list[str] | None = None) -> int:
    """Run the CLI on ``argv`` and return the exit code.

    Every user error is one line ``carpus: error: ...`` on stderr and exit code 2:
    carpus errors, typer/click usage errors (unknown option, bad value; reformatted from
    click's box), and memory exhaustion. Warnings raised by the libraries during the
    run are collected and printed once each, after the run, as
    ``carpus: warning: ...`` (numerical ones in plain words). Ctrl-C exits with 130.
    """
    import warnings

    no_args, usage, click_error = _click_exceptions()
    code = 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            result = app(args=argv, prog_name="carpus", standalone_mode=False)
            code = int(result) if isinstance(result, int) else 0
        except CarpusError as exc:
            _error(str(exc))
            code = 2
        except typer.Exit as exc:
            code = int(exc.exit_code)
        except typer.Abort:
            print("carpus: aborted", file=sys.stderr)
            code = 1
        except no_args as exc:  # the help text, as click shows it
            # rich help is printed (stdout) as the error is made and its message is
            # empty: echoing it would add a stray empty line on stderr
            if exc.format_message().strip():
                exc.show()
            code = 2
        except usage as exc:
            ctx = exc.ctx.command_path if exc.ctx is not None else _command_path(argv)
            _error(f"{exc.format_message()} (see '{ctx} --help')")
            code = 2
        except click_error as exc:
            _error(exc.format_message())
            code = exc.exit_code if exc.exit_code else 2
        except MemoryError as exc:
            _error(f"out of memory ({exc or 'allocation failed'}); lower the run's size or "
                   "set --max-memory so that it is refused before it starts")
            code = 2
        except KeyboardInterrupt:
            print("carpus: interrupted", file=sys.stderr)
            code = 130
    _report_warnings(caught)
    return code


def _click_exceptions() -> tuple[tuple[type, ...], tuple[type, ...], tuple[type, ...]]:
    """(no-args-is-help, usage error, other click error) classes of click and of the
    copy of click that recent typer versions vendor."""
    import importlib

    fams = []
    for mod in ("typer._click.exceptions", "click.exceptions"):
        try:
            fams.append(importlib.import_module(mod))
        except ImportError:
            continue
    return (tuple(m.NoArgsIsHelpError for m in fams if hasattr(m, "NoArgsIsHelpError")),
            tuple(m.UsageError for m in fams), tuple(m.ClickException for m in fams))


def _command_path(argv: list[str] | None) -> str:
    """``carpus SUB ...``: the deepest (sub-)command that ``argv`` names, for the usage
    errors that click raises without a context (e.g. an option missing its value)."""
    cmd = typer.main.get_command(app)
    path = ["carpus"]
    for token in sys.argv[1:] if argv is None else argv:
        sub = getattr(cmd, "commands", {}).get(token)
        if sub is None:
            if token.startswith("-"):
                continue  # an option of the command reached so far
            break  # an argument or an option's value: no deeper command
        cmd, path = sub, [*path, token]
    return " ".join(path)


def _error(message: str) -> None:
    """``carpus: error: <message>`` on one line."""
    text = " ".join(str(message).split())
    print(f"carpus: error: {text}", file=sys.stderr)


def _report_warnings(caught: list) -> None:
    """Each distinct warning once, on one line; numerical ones (RuntimeWarning from
    numpy or scipy) say so in plain words."""
    seen: set[tuple[str, str]] = set()
    for w in caught:
        text = " ".join(str(w.message).split())
        key = (w.category.__name__, text)
        if key in seen:
            continue
        seen.add(key)
        if issubclass(w.category, RuntimeWarning):
            where = Path(str(w.filename)).parts
            lib = next((p for p in ("scipy", "numpy", "numba") if p in where), "a library")
            text = f"a numerical step in {lib} reported '{text}'; check the outputs for NaN"
        elif issubclass(w.category, DeprecationWarning | PendingDeprecationWarning):
            continue  # for developers, not users
        print(f"carpus: warning: {text}", file=sys.stderr)


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
