# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
"""How the plugin's command-line tools end.

Bad input (an :class:`InputError`, a missing file, an unknown component
type in a config) is printed as one line, ``error: ...``, on stderr and the
tool exits with status 2; ``--debug`` shows the traceback instead. Any
other exception is a bug and keeps its traceback (status 1).
"""
import argparse
import sys
from typing import Any, Callable, Optional, Sequence

from ..errors import InputError

__all__ = ['EXIT_BAD_INPUT', 'add_debug_argument', 'is_input_error',
           'error_line', 'run_tool']

#: Exit status of a tool given bad input.
EXIT_BAD_INPUT = 2
#: mmengine's registry names itself in the error for an unknown type.
REGISTRY_MARK = 'registry'
#: First line of the message torch gives an exception re-raised from a
#: DataLoader worker; the original message is its last line.
WORKER_MARK = 'Caught '


def add_debug_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--debug``: show the traceback of an input error."""
    parser.add_argument(
        '--debug', action='store_true',
        help='show the traceback of an input error instead of one line')


def is_input_error(err: BaseException) -> bool:
    """Whether ``err`` reports bad user input rather than a bug."""
    if isinstance(err, (InputError, FileNotFoundError)):
        return True
    return isinstance(err, KeyError) and REGISTRY_MARK in error_line(err)


def error_line(err: BaseException) -> str:
    """The message of ``err`` on one line."""
    message = str(err.args[0]) if isinstance(err, KeyError) and err.args \
        else str(err)
    lines = [line.strip() for line in message.splitlines() if line.strip()]
    if not lines:
        return type(err).__name__
    if lines[0].startswith(WORKER_MARK):
        return lines[-1]
    return ' '.join(lines)


def run_tool(main: Callable[[Optional[Sequence[str]]], Any],
             argv: Optional[Sequence[str]] = None) -> int:
    """Run a tool's ``main(argv)`` and turn input errors into status 2.

    Args:
        main (callable): The tool's entry point; an int it returns is the
            exit status, anything else means 0.
        argv (Sequence[str], optional): Arguments; defaults to
            ``sys.argv[1:]``.

    Returns:
        int: The exit status.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        result = main(argv)
    except Exception as err:
        if '--debug' in argv or not is_input_error(err):
            raise
        print(f'error: {error_line(err)}', file=sys.stderr)
        return EXIT_BAD_INPUT
    return result if isinstance(result, int) else 0
