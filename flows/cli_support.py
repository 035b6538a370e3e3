"""What every ``umigen`` command shares: one-line errors, the Prefect session, the progress display.

Nothing here imports Prefect at module level; ``Session`` starts the temporary API server (see
``flows.runtime``) before anything imports Prefect, so its start-up overlaps the command's own work.
"""

from __future__ import annotations

import contextlib
import re
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer

from schemas.errors import ConflictError, InputError
from tasks.optional import UnavailableError

Results = Annotated[
    Path | None, typer.Option(help="cached task results (default: $UMIGEN_RESULTS_DIR or ~/.umigen/results)")
]
Verbose = Annotated[bool, typer.Option("--verbose", "-v", help="show Prefect's logs")]
"""Options every flow command takes."""
EXIT_INPUT, EXIT_UNAVAILABLE, EXIT_CONFLICT = 2, 3, 4
FLAGS = {"n": "--episodes"}
"""Parameter fields whose flag is not ``--<field with dashes>``."""
_RUST_LOCATION = re.compile(r",? /\S+\.rs:\d+:\d+")


def fail(message: str, code: int) -> NoReturn:
    print(f"error: {message}", file=sys.stderr, flush=True)
    raise typer.Exit(code)


def input_error_line(err: BaseException) -> str:
    """``<file>: <field>: <message>`` (an InputError's own text; a FileNotFoundError's file), on one
    line, without the Rust source locations Lance appends to its errors."""
    if isinstance(err, FileNotFoundError) and err.filename:
        return f"{err.filename}: <file>: {err.strerror or 'not found'}"
    return " ".join(_RUST_LOCATION.sub("", str(err)).split())


@contextlib.contextmanager
def user_errors(*also: type[Exception]) -> Iterator[None]:
    """Bad input (InputError, FileNotFoundError, and ``also``) → one line on stderr, exit 2; a missing
    optional part → one line, exit 3; another writer holding the dataset → one line, exit 4. Flag
    values that a command's parameter model refuses (pydantic's ValidationError) are bad input too,
    named by their flag. Warnings raised meanwhile (e.g. a cached result computed again) are printed
    after the block, one line each, unless it failed: then the error line is the only line."""
    from pydantic import ValidationError

    with warnings.catch_warnings(record=True) as caught, _one_line_errors(ValidationError, also):
        yield
    for w in caught:
        print(f"warning: {' '.join(str(w.message).split())}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def _one_line_errors(validation: type[Exception], also: tuple[type[Exception], ...]) -> Iterator[None]:
    try:
        yield
    except (InputError, FileNotFoundError, *also) as err:
        fail(input_error_line(err), EXIT_INPUT)
    except validation as err:
        fail(str(flag_error(err)), EXIT_INPUT)
    except UnavailableError as err:
        fail(str(err), EXIT_UNAVAILABLE)
    except ConflictError as err:
        fail(str(err), EXIT_CONFLICT)


def flag_error(err: Any) -> InputError:
    """``<command line>: --<flag>: <message>`` for a command's parameter model's ValidationError (its
    first error; the field ``min_episodes_per_task`` is the flag ``--min-episodes-per-task``); another
    model's is named by the model."""
    if not err.title.endswith(("Params", "Settings", "Config")):
        return InputError.from_validation(f"<{err.title}>", err)
    line = InputError.from_validation("<command line>", err)
    field, _, rest = line.field.partition(".")
    flag = FLAGS.get(field, "--" + field.replace("_", "-")) + (f".{rest}" if rest else "")
    return InputError("<command line>", flag, line.message)


def names(values: list[str]) -> list[str]:
    """Repeated and comma-separated option values as one list: ``["a,b", "c"]`` → ``[a, b, c]``."""
    return [name.strip() for value in values for name in value.split(",") if name.strip()]


class Progress:
    """A rich progress display on stderr (a bar per reported step); silent when stderr is no terminal."""

    def __init__(self) -> None:
        from rich.console import Console

        console = Console(stderr=True)
        self.enabled = console.is_terminal
        self._steps: dict[str, Any] = {}
        self._bar = None
        if self.enabled:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                console=console,
                transient=True,
            )

    def __call__(self, step: str, done: int, total: int) -> None:
        if self._bar is None:
            return
        if step not in self._steps:
            self._steps[step] = self._bar.add_task(step, total=total)
        self._bar.update(self._steps[step], completed=done, total=total)

    @contextlib.contextmanager
    def shown(self) -> Iterator[None]:
        from tasks.progress import listening

        with contextlib.ExitStack() as stack:
            if self._bar is not None:
                stack.enter_context(self._bar)
            stack.enter_context(listening(self))
            yield


class Session:
    """A command's Prefect session: quiet defaults, and a temporary API server unless one is set."""

    def __init__(self, verbose: bool) -> None:
        from flows.runtime import configure_prefect, start_temporary_server

        configure_prefect(verbose)
        self.server = start_temporary_server()

    def ready(self) -> None:
        """Wait for the API (the temporary server, if started); call right before the first flow."""
        if self.server is not None:
            self.server.wait()
