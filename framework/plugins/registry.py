"""Registries of arbiters and scenarios: objects, filled lazily from entry points on first lookup.

Built-in plugins and third-party ones arrive the same way, through the entry-point groups ``immunav.arbiters``
and ``immunav.scenarios`` (``name-vN = "module:Class"``). Nothing is imported until a registry is first asked
for a name; a plugin that fails to load is recorded with its error and does not stop the others.

Ids carry a version (``one-door-v0``); looking up the bare name (``one-door``) gives its highest version.
The scenario registry also takes a scenario file's path (``room.yaml``) or a file-backed scenario's id
(``room@0123456789ab``) wherever it takes a name (:mod:`.scenario_file`).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata as md
import logging
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from ..errors import ImmunavError
from .arbiter import Arbiter
from .scenario import Scenario

__all__ = [
    "Registry",
    "PluginInfo",
    "PluginError",
    "arbiters",
    "scenarios",
    "ARBITER_GROUP",
    "SCENARIO_GROUP",
    "split_id",
    "is_frozen_dataclass",
]

log = logging.getLogger(__name__)

ARBITER_GROUP = "immunav.arbiters"
SCENARIO_GROUP = "immunav.scenarios"
_ID = re.compile(r"^(?P<name>[a-z][a-z0-9_-]*?)-v(?P<version>\d+)$")

T = TypeVar("T")


class PluginError(ImmunavError, LookupError):
    """A plugin id that is unknown, duplicated, malformed or failed to load."""


@dataclass(frozen=True)
class PluginInfo:
    """One line of ``immunav plugins``: a plugin that loaded (``error`` None) or one that failed."""

    id: str
    origin: str  # "built in", "code", or the distribution that provides it (with its version)
    description: str = ""
    error: str | None = None
    version: int | None = None  # from the id; None when the id itself is malformed


def split_id(plugin_id: str) -> tuple[str, int]:
    """``"one-door-v0"`` -> ``("one-door", 0)``; a malformed id raises :class:`PluginError`."""
    m = _ID.match(plugin_id)
    if not m:
        raise PluginError(f"plugin id {plugin_id!r} must look like 'name-v0' (lower case, a version suffix)")
    return m["name"], int(m["version"])


def is_frozen_dataclass(config: type) -> bool:
    """Whether a dataclass type is frozen (plugin configurations must be)."""
    params = getattr(config, "__dataclass_params__", None)
    return bool(params is not None and params.frozen)


def _origin(ep: md.EntryPoint) -> str:
    """Who provides an entry point: "built in" for immunav itself, else "<distribution> <version>"."""
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "unknown distribution"
    try:
        name = dist.metadata["Name"] or "unknown distribution"
        version = dist.metadata["Version"]
    except Exception:  # a broken METADATA file must not break the registry
        return "unknown distribution"
    if name.lower().replace("_", "-") == "immunav":
        return "built in"
    return f"{name} {version}" if version else name


def _version_of(plugin_id: str) -> int | None:
    try:
        return split_id(plugin_id)[1]
    except PluginError:
        return None


class Registry(Generic[T]):
    """Plugins of one kind (``base`` subclasses), by versioned id."""

    def __init__(
        self,
        kind: str,
        base: type,
        group: str | None = None,
        entry_points: Iterable[md.EntryPoint] | None = None,
        files: Any = None,
    ) -> None:
        """``files``: names that are files rather than registered ids (:class:`.scenario_file.ScenarioFiles`:
        ``claims(name)``, ``create(name, options)``, ``plugin_class``)."""
        self.kind, self.base, self.group = kind, base, group
        self._files = files
        self._explicit_eps = list(entry_points) if entry_points is not None else None
        self._entries: dict[str, tuple[Any, str]] = {}  # id -> (class or EntryPoint, origin)
        self._errors: dict[str, PluginInfo] = {}
        self._scanned = group is None and entry_points is None

    # ---------------------------------------------------------------- registration
    def register(self, plugin_id: str, cls: type, *, origin: str = "code") -> None:
        """Register ``cls`` under ``plugin_id`` now (entry points are the usual way; this is for code and tests)."""
        self._scan()
        split_id(plugin_id)
        self._check_class(plugin_id, cls, origin)
        if plugin_id in self._entries:
            raise PluginError(
                f"{self.kind} {plugin_id!r} from {origin} is already registered by {self._entries[plugin_id][1]}"
            )
        self._entries[plugin_id] = (cls, origin)

    def _check_class(self, plugin_id: str, cls: Any, origin: str) -> None:
        if not (isinstance(cls, type) and issubclass(cls, self.base)):
            raise PluginError(
                f"{self.kind} {plugin_id!r} from {origin}: {cls!r} is not a subclass of "
                f"{self.base.__module__}.{self.base.__name__}"
            )
        missing = sorted(getattr(cls, "__abstractmethods__", ()))
        if missing:
            raise PluginError(
                f"{self.kind} {plugin_id!r} from {origin}: {cls.__name__} does not implement {', '.join(missing)}"
            )
        config = getattr(cls, "Config", None)
        if not (isinstance(config, type) and dataclasses.is_dataclass(config) and is_frozen_dataclass(config)):
            raise PluginError(
                f"{self.kind} {plugin_id!r} from {origin}: {cls.__name__}.Config must be a frozen "
                f"dataclass, got {config!r}"
            )

    def _entry_points(self) -> list[md.EntryPoint]:
        if self._explicit_eps is not None:
            return self._explicit_eps
        return list(md.entry_points(group=self.group)) if self.group else []

    def _scan(self) -> None:
        """Record the entry points (not yet imported) the first time anything is asked."""
        if self._scanned:
            return
        self._scanned = True
        try:
            eps = self._entry_points()
        except Exception as exc:  # a broken installed distribution must not take the registry down
            log.warning("cannot list entry points of %s: %s", self.group, exc)
            self._errors[f"({self.group})"] = PluginInfo(
                f"({self.group})", "entry points", error=f"cannot list entry points: {exc}"
            )
            return
        for ep in eps:
            origin = _origin(ep)
            try:
                split_id(ep.name)
            except PluginError as exc:
                self._errors[f"{ep.name} ({origin})"] = PluginInfo(
                    ep.name, origin, error=f"{self.kind} from {origin} ({ep.value}): {exc}"
                )
                continue
            if ep.name in self._entries:
                prev_obj, prev = self._entries[ep.name]
                if prev == origin and getattr(prev_obj, "value", None) == ep.value:
                    continue  # the same distribution seen twice on sys.path (e.g. an editable install)
                msg = (
                    f"duplicate {self.kind} id {ep.name!r}: provided by {prev} and by {origin} "
                    f"({ep.value}); keeping the one from {prev}"
                )
                log.warning(msg)
                self._errors[f"{ep.name} ({origin})"] = PluginInfo(
                    ep.name, origin, error=msg, version=_version_of(ep.name)
                )
                continue
            self._entries[ep.name] = (ep, origin)

    def _load(self, plugin_id: str) -> type:
        obj, origin = self._entries[plugin_id]
        if isinstance(obj, md.EntryPoint):
            try:
                cls = obj.load()
                self._check_class(plugin_id, cls, origin)
            except PluginError as exc:
                del self._entries[plugin_id]
                self._errors[plugin_id] = PluginInfo(plugin_id, origin, error=str(exc), version=_version_of(plugin_id))
                raise
            except Exception as exc:  # any import-time failure of a third-party module
                del self._entries[plugin_id]
                msg = (
                    f"{self.kind} {plugin_id!r} from {origin} failed to load ({obj.value}): {type(exc).__name__}: {exc}"
                )
                self._errors[plugin_id] = PluginInfo(plugin_id, origin, error=msg, version=_version_of(plugin_id))
                log.warning(msg)
                raise PluginError(msg) from exc
            self._entries[plugin_id] = (cls, origin)
            return cls
        return obj

    # ---------------------------------------------------------------- lookup
    def resolve(self, name: str) -> str:
        """The full id for ``name`` (a full id, or a bare name meaning its highest version; a file's id)."""
        if self._files is not None and self._files.claims(name):
            return self._files.resolve(name)
        self._scan()
        if name in self._entries:
            return name
        if name in self._errors:
            raise PluginError(self._errors[name].error or f"{self.kind} {name!r} failed to load")
        versions = [(v, i) for i in self._entries for n, v in [split_id(i)] if n == name]
        if versions:
            return max(versions)[1]
        failed = [i for i in self._errors.values() if i.id.rsplit("-v", 1)[0] == name]
        if failed:
            raise PluginError(failed[0].error or f"{self.kind} {name!r} failed to load")
        known = ", ".join(self.ids()) or "(none)"
        raise PluginError(f"unknown {self.kind} {name!r}; known: {known}")

    def get(self, name: str) -> type:
        """The plugin class for ``name``, importing it if needed."""
        if self._files is not None and self._files.claims(name):
            return self._files.plugin_class
        return self._load(self.resolve(name))

    def create(self, name: str, options: dict[str, Any] | None = None) -> Any:
        """An instance of plugin ``name`` configured from ``options`` (see :func:`.config.make_config`)."""
        from .config import make_config

        if self._files is not None and self._files.claims(name):
            return self._files.create(name, options)
        plugin_id = self.resolve(name)
        cls: Any = self._load(plugin_id)
        return cls(make_config(cls.Config, options, owner=f"{self.kind} {plugin_id}"))

    def ids(self) -> list[str]:
        self._scan()
        return sorted(self._entries)

    def __contains__(self, name: str) -> bool:
        try:
            self.resolve(name)
        except PluginError:
            return False
        return True

    def infos(self) -> list[PluginInfo]:
        """Every plugin (loading each, to read its description) and every plugin that failed."""
        out = []
        for plugin_id in self.ids():
            origin = self._entries[plugin_id][1]
            try:
                cls = self._load(plugin_id)
            except PluginError:
                continue
            doc = getattr(cls, "description", "") or "".join((cls.__doc__ or "").strip().splitlines()[0:1])
            out.append(PluginInfo(plugin_id, origin, str(doc), version=_version_of(plugin_id)))
        return out + sorted(self._errors.values(), key=lambda i: i.id)

    def errors(self) -> list[PluginInfo]:
        """The plugins that failed (so far: entry points are imported on first lookup, or by :meth:`infos`)."""
        self._scan()
        return sorted(self._errors.values(), key=lambda i: i.id)


@functools.cache
def arbiters() -> Registry[Arbiter]:
    """The default arbiter registry (entry-point group ``immunav.arbiters``)."""
    return Registry("arbiter", Arbiter, ARBITER_GROUP)


@functools.cache
def scenarios() -> Registry[Scenario]:
    """The default scenario registry (entry-point group ``immunav.scenarios``), which also reads scenario files."""
    from .scenario_file import ScenarioFiles

    return Registry("scenario", Scenario, SCENARIO_GROUP, files=ScenarioFiles())
