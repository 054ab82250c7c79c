"""Checking what users give and writing what they asked for, in one place for every command and loader.

- Numbers: :func:`finite_float`, :func:`bounded_int`, :func:`check_seed` (seeds are 0 … 2^63 − 1, what SQLite
  and NumPy hold). A bool is never a number here, a float is never a whole number, NaN and ±inf are never a
  float, and the error names the value, where it came from and what is allowed.
- JSON documents: :func:`read_json_file` reads a regular file of at most ``max_bytes`` as UTF-8, refuses
  nesting deeper than ``max_depth`` before parsing (so no ``RecursionError``), ``NaN``/``Infinity`` (not JSON)
  and numbers beyond what a float holds; :func:`check_type` checks one field's type.
- Files: :func:`atomic_write` writes to a temporary file next to the target and renames it over the target only
  when everything was written and flushed, so a full disk leaves the old file (or none) and one
  :class:`InputError` naming the file; a device or FIFO (``/dev/stdout``) is written directly.
  :func:`check_writable` checks an output (a file, or a folder of files) before any work that would end in
  writing it, so a path that cannot be written is refused at once, not after a simulation.

Every error is an :class:`InputError` (a ``ValueError``), which the command line reports as one line, exit 2.
This module imports only :mod:`.errors`, so every layer may use it.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import reprlib
import stat
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from .errors import InputError

__all__ = [
    "InputError",
    "OptionSpec",
    "option",
    "MAX_CYCLES",
    "MAX_SIM_S",
    "MAX_COUNT",
    "MAX_ROBOTS",
    "MAX_POPSIZE",
    "MAX_BOUND",
    "MAX_LASER_BEAMS",
    "MAX_NOISE",
    "MAX_WHEEL_NOISE",
    "MAX_SEED",
    "MAX_JSON_BYTES",
    "MAX_JSON_DEPTH",
    "finite_float",
    "bounded_int",
    "check_seed",
    "check_type",
    "json_depth",
    "parse_json",
    "read_json_file",
    "atomic_write",
    "check_writable",
    "describe",
]

MAX_SEED = 2**63 - 1  # the largest seed: an SQLite INTEGER, a NumPy int64
MAX_JSON_BYTES = 16 * 1024 * 1024  # a mapping file is a few kB
MAX_JSON_DEPTH = 64  # nesting of arrays and objects; the formats read here need 4
# Upper bounds of what a user may ask for, so that a typo cannot ask for years of work or all the memory.
MAX_CYCLES = 10_000  # cycles in one run (the longest measured learning run has 1,000)
MAX_SIM_S = 1_000_000.0  # simulated seconds: a time limit, a budget (the paper's limit is 1,000 s)
MAX_COUNT = 1_000_000  # episodes, seeds, generations, ...: any count of runs
MAX_ROBOTS = 256  # robots in one arena (the largest built-in arena, swarm-v0 enlarged, holds 256)
MAX_POPSIZE = 10_000  # CMA-ES candidates per generation (the default is 10)
MAX_BOUND = 1e6  # |a bound| of a trained parameter (the paper's values are within +-10)
MAX_LASER_BEAMS = 3601  # ten times the paper's 361
MAX_NOISE = 10.0  # a sensor's noise standard deviation, m
MAX_WHEEL_NOISE = 0.99  # the wheels' noise std, a fraction of the speed (WorldConfig takes [0, 1))


@dataclass(frozen=True)
class OptionSpec:
    """What a configuration field says about the option that sets it (:func:`option`): the name (a command-line
    flag ``--name`` and a flat keyword ``name`` with ``_`` for ``-``), the help line, its ``kind`` (``"int"``,
    ``"float"`` or ``"choice"``), the bounds of a number (``strict``: the minimum itself is refused), the
    allowed words of a choice, a metavar."""

    name: str
    help: str
    kind: str = "float"
    minimum: float | None = None
    maximum: float | None = None
    strict: bool = False
    choices: tuple[str, ...] = ()
    metavar: str | None = None
    noun: str | None = None  # what a choice is called in an error ("behaviour set"); default: the name

    @property
    def keyword(self) -> str:
        return self.name.replace("-", "_")

    def check(self, value: Any) -> Any:
        """``value`` checked against the kind, bounds or choices; an :class:`InputError` says what is allowed."""
        if self.kind == "choice":
            if value not in self.choices:
                noun = self.noun or self.name
                raise InputError(f"unknown {noun} {describe(value)}; valid: {', '.join(self.choices)}")
            return value
        if self.kind == "int":
            lo, hi = (None if b is None else int(b) for b in (self.minimum, self.maximum))
            return bounded_int(value, self.keyword, minimum=lo, maximum=hi)
        return finite_float(value, self.keyword, minimum=self.minimum, maximum=self.maximum, strict_minimum=self.strict)


def option(default: Any, name: str, help: str, **spec: Any) -> Any:
    """A dataclass field with ``default`` that a command-line flag and a flat keyword set (:class:`OptionSpec`:
    ``name``, ``help`` and the bounds); ``immunav run --help`` and ``docs/cli.md`` (Bounds) list them."""
    return field(default=default, metadata={"option": OptionSpec(name, help, **spec)})


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxtuple, _SHORT.maxdict, _SHORT.maxset = 3, 8, 8, 6, 6
_SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 200, 200, 200


def describe(value: Any, limit: int = 60) -> str:
    """``repr(value)``, shortened to ``limit`` characters (a 400-digit number or a long list stays readable).

    The text is built shortened (:mod:`reprlib`: a few items of each list, a few levels deep), never whole and
    cut afterwards, so a huge value (a list of a billion items, a deeply shared structure) costs no memory."""
    try:
        text = _SHORT.repr(value)
    except Exception:  # a repr that fails (say, an int beyond Python's digit limit)
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 5] + "…" + text[-4:]


def finite_float(
    value: Any,
    what: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict_minimum: bool = False,
) -> float:
    """``value`` as a finite float within [``minimum``, ``maximum``] (``minimum`` excluded if ``strict_minimum``).

    Accepts ints and floats (not bools) and numeric strings; ``what`` names the value in the error.
    """
    if isinstance(value, bool):
        raise InputError(f"{what} must be a number, got {describe(value)}")
    try:
        v = float(value.strip() if isinstance(value, str) else value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {describe(value)}") from None
    except OverflowError:  # an int beyond 1.8e308
        raise InputError(f"{what} must be a finite number, got {describe(value)} (too large)") from None
    if not math.isfinite(v):
        raise InputError(f"{what} must be a finite number, got {describe(value)}")
    low_ok = minimum is None or (v > minimum if strict_minimum else v >= minimum)
    if not low_ok or (maximum is not None and v > maximum):
        raise InputError(f"{what} must be {_range(minimum, maximum, strict_minimum)}, got {describe(value)}")
    return v


def bounded_int(value: Any, what: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as an int within [``minimum``, ``maximum``]: an int (not a bool), a whole-number string, or an
    integral NumPy scalar; a float, even 3.0, is refused (it is not a whole number the user wrote)."""
    if isinstance(value, bool):
        raise InputError(f"{what} must be a whole number, got {describe(value)}")
    if isinstance(value, str):
        text = value.strip()
        if len(text.lstrip("+-")) > 30:  # beyond any bound used here; int() of 10^5 digits is slow
            raise InputError(f"{what} must be {_range(minimum, maximum)}, got {describe(value)}")
        try:
            v = int(text, 10)
        except ValueError:
            raise InputError(f"{what} must be a whole number, got {describe(value)}") from None
    elif isinstance(value, int):
        v = value
    elif hasattr(value, "dtype") and getattr(value.dtype, "kind", "") in "iu" and getattr(value, "ndim", 1) == 0:
        v = int(value)
    else:
        raise InputError(f"{what} must be a whole number, got {describe(value)}")
    if (minimum is not None and v < minimum) or (maximum is not None and v > maximum):
        raise InputError(f"{what} must be {_range(minimum, maximum)}, got {describe(value)}")
    return v


def check_seed(value: Any, what: str = "seed") -> int:
    """A seed: a whole number 0 … 2^63 − 1."""
    try:
        return bounded_int(value, what, minimum=0, maximum=MAX_SEED)
    except InputError:
        raise InputError(f"{what}: seeds are whole numbers 0 .. {MAX_SEED} (2^63 - 1), got {describe(value)}") from None


def check_type(value: Any, kind: type | tuple[type, ...], what: str) -> Any:
    """``value`` if it is a ``kind`` (a bool is not an int here), else an :class:`InputError` naming ``what``."""
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if isinstance(value, bool) and bool not in kinds:
        ok = False
    else:
        ok = isinstance(value, kinds)
    if not ok:
        names = " or ".join(_TYPE_NAMES.get(k, k.__name__) for k in kinds)
        raise InputError(f"{what} must be {names}, got {_TYPE_NAMES.get(type(value), type(value).__name__)}")
    return value


_TYPE_NAMES = {
    dict: "a JSON object",
    list: "a JSON array",
    str: "a string",
    int: "a whole number",
    float: "a number",
    bool: "true or false",
    type(None): "null",
}


def _range(minimum: float | None, maximum: float | None, strict_minimum: bool = False) -> str:
    low = None if minimum is None else f"{'>' if strict_minimum else '>='} {_num(minimum)}"
    high = None if maximum is None else f"<= {_num(maximum)}"
    if low and high and not strict_minimum:
        return f"between {_num(minimum or 0)} and {_num(maximum or 0)}"
    if low and high:
        return f"{low} and {high}"
    return low or high or "a finite number"


def _num(x: float) -> str:
    if isinstance(x, int) or (float(x).is_integer() and abs(x) < 1e16):
        return str(int(x))
    return f"{x:g}"


# ---------------------------------------------------------------------------------------------- JSON
def json_depth(text: str, limit: int) -> int:
    """The deepest nesting of arrays/objects in ``text`` (strings skipped), stopping once it passes ``limit``."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > limit:
                    return deepest
        elif ch in "]}":
            depth -= 1
    return deepest


def _no_constant(name: str) -> Any:
    raise InputError(f"{name} is not a JSON number (write a finite number)")


def _checked_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise InputError(f"the number {describe(text)} is beyond what a float holds (±1.8e308)")
    return v


def parse_json(text: str, source: str, *, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """``text`` as JSON; ``source`` (a file name) starts every error. Depth, ``NaN``, ``Infinity`` and numbers
    beyond a float are refused with an :class:`InputError`."""
    if json_depth(text, max_depth) > max_depth:
        raise InputError(f"{source}: nested deeper than {max_depth} levels")
    try:
        return json.loads(text, parse_constant=_no_constant, parse_float=_checked_float)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}: not valid JSON: {exc}") from None
    except (ValueError, RecursionError) as exc:  # an integer of more than 4300 digits, ...
        raise InputError(f"{source}: not valid JSON: {exc}") from None


def read_json_file(
    path: str | os.PathLike[str],
    what: str = "file",
    *,
    max_bytes: int = MAX_JSON_BYTES,
    max_depth: int = MAX_JSON_DEPTH,
) -> Any:
    """The JSON document in the regular file ``path``: UTF-8 (a BOM allowed), at most ``max_bytes``."""
    try:
        p = Path(path)
        name = str(p)
        if not p.exists():
            raise InputError(f"cannot read {what} {name!r}: it does not exist")
        if not p.is_file():
            raise InputError(f"cannot read {what} {name!r}: it is not a regular file")
        with p.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except InputError:
        raise
    except OSError as exc:
        raise InputError(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    except ValueError as exc:  # an embedded NUL in the path, ...
        raise InputError(f"cannot read {what} {describe(str(path))}: {exc}") from None
    if len(data) > max_bytes:
        raise InputError(f"cannot read {what} {name!r}: it is larger than {max_bytes // 1024} KiB")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{what} {name!r} is not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start})"
        ) from None
    return parse_json(text, name, max_depth=max_depth)


# ---------------------------------------------------------------------------------------------- writing
@contextlib.contextmanager
def atomic_write(
    path: str | os.PathLike[str], mode: str = "w", *, what: str = "file", **open_kwargs: Any
) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` for writing; on a clean exit flush, fsync and rename it to ``path``.

    Any ``OSError`` (no space, no permission, a missing folder) becomes an :class:`InputError` naming ``path``
    and the reason, and the temporary file is removed: ``path`` is either the old file or the whole new one.
    """
    target = Path(path)
    where = f"cannot write {what} {str(target)!r}"
    if target.exists() and not target.is_file() and not target.is_dir():  # /dev/stdout, a FIFO: write through
        try:
            with open(target, mode, **open_kwargs) as fh:
                yield fh
        except OSError as exc:
            raise InputError(f"{where}: {exc.strerror or exc}") from None
        return
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=str(target.parent) or ".")
        os.chmod(tmp, _mode_for(target))
    except OSError as exc:
        raise InputError(f"{where}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise InputError(f"{where}: {exc}") from None
    ok = False
    try:
        with os.fdopen(fd, mode, **open_kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        if target.is_dir():
            raise InputError(f"{where}: it is a folder")
        os.replace(tmp, target)
        ok = True
    except OSError as exc:
        raise InputError(f"{where}: {exc.strerror or exc}") from None
    finally:
        if not ok:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def _mode_for(target: Path) -> int:
    """The permissions a plain ``open(target, "w")`` would give: the old file's, or 0o666 less the umask."""
    try:
        return target.stat().st_mode & 0o777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def check_writable(
    path: str | os.PathLike[str], what: str, *, folder: bool = False, makes_folders: bool = False
) -> None:
    """Refuse, with an :class:`InputError` naming ``what`` and the path, an output that cannot be written, before
    any work: nothing is created or changed.

    A file (``folder=False``): not a folder; if it exists and is not a regular file, only a pipe or FIFO with a
    reader, a socket, a terminal or the null device is taken (they are written directly, as
    :func:`atomic_write` does; ``/dev/full`` and other devices are refused); otherwise its folder must exist
    (or, with ``makes_folders``, its nearest existing parent) and a file must be creatable in it, which is
    tried. A folder (``folder=True``): if it exists, a folder where a file can be created, else its nearest
    existing parent (the writers make the missing folders)."""
    target = Path(path)
    name = _path_text(target)
    if "\0" in str(target):
        raise InputError(f"{what} {name} cannot be a path: it holds a NUL character")
    try:
        if folder:
            if target.exists() and not target.is_dir():
                raise InputError(f"{what} {name} is not a folder")
            _probe_folder(target if target.is_dir() else _nearest_parent(target, what, name), what, name)
            return
        if target.is_dir():
            raise InputError(f"{what} {name} is a folder; give a file name")
        if target.exists() and not target.is_file():
            _check_stream(target, what, name)
            return
        parent = target.parent
        if not parent.is_dir():
            if not makes_folders:
                raise InputError(f"{what} {name}: folder {_path_text(parent)} does not exist")
            parent = _nearest_parent(parent, what, name)
        _probe_folder(parent, what, name)
    except ValueError as exc:  # an embedded NUL, a name too long for the OS
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{what} {name} cannot be a path: {exc}") from None
    except OSError as exc:
        raise InputError(f"cannot write {what} {name}: {exc.strerror or exc}") from None


def _nearest_parent(path: Path, what: str, name: str) -> Path:
    """The nearest folder at or above ``path`` that exists (a file there is an error)."""
    here = path
    while not here.exists():
        if here.parent == here:
            break
        here = here.parent
    if here.exists() and not here.is_dir():
        raise InputError(f"cannot write {what} {name}: {_path_text(here)} is a file, not a folder")
    return here


def _probe_folder(folder: Path, what: str, name: str) -> None:
    """Create and remove a file in ``folder``: permissions, a read-only file system, a place such as /proc."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".immunav-check-", suffix=".tmp", dir=str(folder) or ".")
    except OSError as exc:
        raise InputError(
            f"cannot write {what} {name}: folder {_path_text(folder)} is not writable ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def _check_stream(target: Path, what: str, name: str) -> None:
    """An existing output that is not a regular file: a pipe or FIFO with a reader, a socket, a terminal or the
    null device is written directly; anything else (``/dev/full``, a disk, a FIFO nobody reads) is refused."""
    mode = target.stat().st_mode
    if stat.S_ISFIFO(mode):
        try:  # without a reader, opening a FIFO to write would block forever: non-blocking, it fails at once
            fd = os.open(target, os.O_WRONLY | os.O_NONBLOCK)
        except OSError as exc:
            raise InputError(f"cannot write {what} {name}: a FIFO that nobody reads ({exc.strerror or exc})") from None
        os.close(fd)
        return
    if stat.S_ISSOCK(mode):
        return
    if stat.S_ISCHR(mode):
        if target.stat().st_rdev == os.stat(os.devnull).st_rdev:
            return
        try:
            fd = os.open(target, os.O_WRONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
        except OSError as exc:
            raise InputError(f"cannot write {what} {name}: {exc.strerror or exc}") from None
        try:
            if os.isatty(fd):
                return
        finally:
            os.close(fd)
    raise InputError(
        f"{what} {name} is a device, not a regular file (a file, a pipe, a terminal or {os.devnull} can be written)"
    )


def _path_text(path: Path) -> str:
    """A path quoted whole, as ``repr(str(path))`` (shortened only past 1000 characters, what no OS path needs)."""
    text = repr(str(path))
    return text if len(text) <= 1000 else text[:995] + "…" + text[-4:]
