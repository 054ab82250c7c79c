"""The errors a user can cause and fix, under one base, and the exit code of each (layer 1: imports nothing).

Every error immunav raises for something a user gave or asked for is an :class:`ImmunavError`; a command line
(``immunav ...``) catches that base once and prints its message as one line (no traceback) with the exit code
:data:`EXIT_CODES` gives the innermost class in it. The kinds:

- :class:`InputError` (exit 2): an option, a value, a name or a setting that cannot be used; the message says
  what is allowed. Also a ``ValueError``.
- :class:`DataError` (exit 2): a file or record that cannot be read, written or used (a results database, a
  trace, a video, a policy file); the message names the file and why.
- :class:`PluginFailure` (exit 1): a plugin that does not keep its contract.

Older classes keep their old bases beside these (``PluginError`` is still a ``LookupError``, ``TraceError`` a
``ValueError``), so code that catches those still does.
"""

from __future__ import annotations

__all__ = ["ImmunavError", "InputError", "DataError", "PluginFailure", "EXIT_CODES", "exit_code"]


class ImmunavError(Exception):
    """Something a user can fix: a bad input, a file that cannot be used, a plugin that breaks its contract."""


class InputError(ImmunavError, ValueError):
    """Something a user gave (an option, a file, a value) that cannot be used; the message says what is allowed."""


class DataError(ImmunavError):
    """A file or stored record that cannot be read, written or used; the message names it and why."""


class PluginFailure(ImmunavError):
    """A plugin that does not keep the arbiter, scenario or command contract; the message names the plugin."""


#: The exit code of each kind (the innermost listed class of an error decides); the codes that are not errors
#: (0 done, 70 a bug in immunav, 128 + N a signal) are those of :mod:`immunav.framework.cli.failures`.
EXIT_CODES: dict[type[ImmunavError], int] = {
    PluginFailure: 1,
    InputError: 2,
    DataError: 2,
    ImmunavError: 2,
}


def exit_code(exc: ImmunavError) -> int:
    """The code a command exits with for ``exc`` (:data:`EXIT_CODES`)."""
    for cls in type(exc).__mro__:
        if cls in EXIT_CODES:
            return EXIT_CODES[cls]
    return EXIT_CODES[ImmunavError]
