"""Generators of files from elsewhere for ``benchmarks/fuzz.py``: file kinds (FIFOs, devices, folders, sparse
files), YAML alias bombs, scenario files with huge numbers, damaged results rows, crafted training states and
crafted Stable-Baselines3 policies. Each is a :class:`~immunav.framework.testing.fuzz_loaders.Loader`; a crafted
pickle in them would create a marker file when unpickled, and a loader that finds the marker raises, so a
marker counts as a crash."""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import sqlite3
import time
import zipfile
from pathlib import Path
from typing import Any

from immunav.framework.testing.fuzz_loaders import Loader
from immunav.framework.testing.strategies import hypothesis_strategies, json_documents

__all__ = ["file_loaders", "MARKER"]

MARKER = "MARKER-written-by-a-crafted-file"


class _Payload:
    """Unpickling this creates the marker file: harmless, and visible if anything ever unpickled it."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self) -> tuple[Any, ...]:
        return (open, (self.path, "w"))


def _marker(folder: Path) -> Path:
    return folder / MARKER


def _no_marker(folder: Path) -> None:
    if _marker(folder).exists():
        _marker(folder).unlink()
        raise RuntimeError("MARKER: a crafted file ran code")


def _evil(folder: Path) -> bytes:
    return pickle.dumps(_Payload(str(_marker(folder))))


# ---------------------------------------------------------------------------------------------- file kinds
_KINDS = ("fifo", "dev-zero", "dev-urandom", "folder", "sparse", "empty", "loop", "missing", "pickle")
_TARGETS = ("scenario", "state", "policy-npz", "policy-zip", "results", "mapping")


def _place(kind: str, path: Path, folder: Path) -> None:
    if kind == "fifo":
        os.mkfifo(path)
    elif kind in ("dev-zero", "dev-urandom"):
        path.symlink_to("/dev/" + kind.split("-")[1])
    elif kind == "folder":
        path.mkdir()
    elif kind == "sparse":
        with open(path, "wb") as fh:
            fh.truncate(3 * 1024**3)
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "loop":
        path.symlink_to(path.name)
    elif kind == "pickle":
        path.write_bytes(_evil(folder))


def _open_as(target: str, path: Path) -> Any:
    from immunav.agents.idiotypic.mappings import Mapping
    from immunav.agents.idiotypic.training import TrainSettings, _resumed_state
    from immunav.agents.policy import load_policy
    from immunav.framework.batch import ResultStore
    from immunav.framework.errors import DataError, ImmunavError
    from immunav.framework.plugins.registry import scenarios

    if target == "scenario":
        return scenarios().create(str(path))
    if target == "state":
        return _resumed_state(path, TrainSettings())
    if target in ("policy-npz", "policy-zip"):
        return load_policy(path)
    if target == "results":
        with ResultStore(path, readonly=True) as store:
            return store.rows()
    try:
        return Mapping.load(path)
    except (ValueError, OSError) as exc:  # MappingError is a ValueError of immunav's own
        if isinstance(exc, ImmunavError):
            raise
        raise DataError(str(exc)) from None


def _file_kind(value: tuple[str, str], folder: Path) -> Any:
    kind, target = value
    suffix = {"scenario": ".yaml", "policy-npz": ".npz", "policy-zip": ".zip", "results": ".sqlite"}.get(
        target, ".json"
    )
    path = folder / f"kind-{time.monotonic_ns()}{suffix}"
    _place(kind, path, folder)
    try:
        return _open_as(target, path)
    finally:
        if path.is_dir() and not path.is_symlink():
            path.rmdir()
        elif path.is_symlink() or path.exists():
            path.unlink()
        _no_marker(folder)


# ---------------------------------------------------------------------------------------------- YAML
def _alias_bomb(value: tuple[int, int, str], folder: Path) -> Any:
    """Anchors of ``width`` aliases each, ``depth`` deep, the last used at key ``where``."""
    from immunav.framework.plugins.scenario_file import scenario_from_text

    width, depth, where = value
    lines = [f"a0: &a0 [{', '.join(['lol'] * width)}]"]
    for d in range(1, depth):
        lines.append(f"a{d}: &a{d} [{', '.join([f'*a{d - 1}'] * width)}]")
    lines.append(f"{where}: *a{depth - 1}")
    return scenario_from_text("\n".join(lines), label="bomb.yaml")


def _shipped(name: str) -> str:
    from importlib import resources

    return resources.files("immunav.scenarios").joinpath("files", name).read_text()


def _big_number(value: tuple[str, int, str], folder: Path) -> Any:
    """A shipped scenario file with its ``k``-th number replaced by ``number``."""
    import re

    from immunav.framework.plugins.scenario_file import scenario_from_text

    name, k, number = value
    text = _shipped(name)
    spans = [m.span() for m in re.finditer(r"(?<![\w.])-?\d+(\.\d+)?(?![\w.])", text)]
    if spans:
        a, b = spans[k % len(spans)]
        text = text[:a] + number + text[b:]
    return scenario_from_text(text, label=name)


def _many_elements(value: tuple[str, int], folder: Path) -> Any:
    from immunav.framework.plugins.scenario_file import scenario_from_text

    group, n = value
    shape = "cylinder: [0.0, 0.0, 0.01]" if group == "obstacles" else "box: [0.0, 0.0, 0.01, 0.01]"
    rows = "".join(f"  - {{name: e{i}, {shape}}}\n" for i in range(n))
    return scenario_from_text(_shipped("one-door-v0.yaml") + f"{group}:\n" + rows, label="many.yaml")


# ---------------------------------------------------------------------------------------------- rows
_EDITS = (
    "UPDATE episodes SET metrics_json = json_set(metrics_json, '$.{key}', {value}) WHERE id = 1",
    "UPDATE episodes SET metrics_json = json_remove(metrics_json, '$.{key}') WHERE id = 1",
    "UPDATE episodes SET metrics_json = {value} WHERE id = 1",
    "UPDATE episodes SET config_json = json_set(config_json, '$.{key}', {value}) WHERE id = 1",
    "UPDATE episodes SET seed = {value} WHERE id = 1",
    "ALTER TABLE episodes DROP COLUMN {column}",
    "ALTER TABLE episodes RENAME COLUMN {column} TO x{column}",
    "PRAGMA user_version = {number}",
)
_KEYS = ("passed", "time_s", "collisions", "fitness", "per_cycle", "passes", "arbiter", "sim", "scenario")
_VALUES = ("'x'", "NULL", "1e999", "-1", "json('[]')", "json('{}')", "json('[{\"passed\": 1}]')", "'[1]'", "9e18")
_COLUMNS = ("wall_s", "metrics_json", "git_commit", "backend", "settings")


def _damaged_row(value: tuple[bytes, int, str, str, str, int], folder: Path) -> Any:
    from immunav.framework.batch import ResultStore
    from immunav.framework.batch.summary import summarise

    db, edit, key, val, column, number = value
    path = folder / f"rows-{time.monotonic_ns()}.sqlite"
    path.write_bytes(db)
    try:
        con = sqlite3.connect(path)
        try:
            con.execute(_EDITS[edit % len(_EDITS)].format(key=key, value=val, column=column, number=number))
            con.commit()
        except sqlite3.Error:
            pass
        finally:
            con.close()
        with ResultStore(path, readonly=True) as store:
            return summarise(store.rows())
    finally:
        path.unlink(missing_ok=True)


# ---------------------------------------------------------------------------------------------- checkpoints, policies
def _state_seed() -> dict[str, Any]:
    from immunav.agents.idiotypic.training import TrainSettings, _new_state

    state = _new_state(Path("/nonexistent/never-written"), TrainSettings())
    state.pop("es")
    return json.loads(json.dumps(state))


def _checkpoint(value: tuple[str, Any], folder: Path) -> Any:
    from immunav.agents.idiotypic.training import TrainSettings, _resumed_state

    kind, doc = value
    path = folder / f"state-{time.monotonic_ns()}.json.state"
    if kind == "pickle":
        path.write_bytes(_evil(folder))
    elif kind == "pickle-in-json":
        path.write_text(
            json.dumps({"format": "immunav-train-state", "version": 2, "es": base64.b64encode(_evil(folder)).decode()})
        )
    else:
        path.write_text(json.dumps(doc))
    try:
        return _resumed_state(path, TrainSettings())
    finally:
        path.unlink(missing_ok=True)
        _no_marker(folder)


def _sb3_data() -> dict[str, Any]:
    box = "<class 'gymnasium.spaces.box.Box'>"
    return {
        "observation_space": {":type:": box, ":serialized:": "", "_shape": [10], "dtype": "float32"},
        "action_space": {":type:": "<class 'gymnasium.spaces.discrete.Discrete'>", ":serialized:": "", "n": "12"},
        "policy_kwargs": {},
    }


def _policy_zip(value: tuple[Any, str, int], folder: Path) -> Any:
    import torch

    from immunav.agents.policy.sb3_zip import load_sb3_zip

    data, weights, hidden = value
    evil = base64.b64encode(_evil(folder)).decode()
    if isinstance(data, dict):
        for part in ("observation_space", "action_space", "policy_kwargs", "policy_class"):
            if isinstance(data.get(part), dict) and data[part].get(":serialized:") == "":
                data[part][":serialized:"] = evil
    if weights == "pickle":
        pth = _evil(folder)
    elif weights == "junk":
        pth = os.urandom(64)
    else:
        buf = io.BytesIO()
        net = {
            "mlp_extractor.policy_net.0.weight": torch.zeros(hidden, 10),
            "mlp_extractor.policy_net.0.bias": torch.zeros(hidden),
            "action_net.weight": torch.zeros(12 if weights == "ok" else 5, hidden),
            "action_net.bias": torch.zeros(12 if weights == "ok" else 5),
        }
        if weights == "object":
            net["extra"] = _Payload(str(_marker(folder)))  # type: ignore[assignment]
        torch.save(net, buf)
        pth = buf.getvalue()
    path = folder / f"policy-{time.monotonic_ns()}.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps(data))
        z.writestr("policy.pth", pth)
        z.writestr("pytorch_variables.pth", _evil(folder))
    try:
        return load_sb3_zip(path)
    finally:
        path.unlink(missing_ok=True)
        _no_marker(folder)


def file_loaders(results_db: bytes) -> dict[str, Loader]:
    """The loaders of files from elsewhere, by name (``results_db``: a valid results file to damage)."""
    st = hypothesis_strategies()
    numbers = st.sampled_from(["1e300", "1.0e300", "1e6", "1.0e6", "-1.0e9", "100000000000000000000", "0.0", "-0.0"])
    files = sorted(f for f in ("one-door-v0.yaml", "two-room-v0.yaml", "arena-v0.yaml"))
    state = _state_seed()
    return {
        "file-kinds": Loader("file-kinds", st.tuples(st.sampled_from(_KINDS), st.sampled_from(_TARGETS)), _file_kind),
        "alias-bombs": Loader(
            "alias-bombs",
            st.tuples(st.integers(1, 12), st.integers(1, 12), st.sampled_from(["id", "description", "rooms", "walls"])),
            _alias_bomb,
        ),
        "big-numbers": Loader(
            "big-numbers", st.tuples(st.sampled_from(files), st.integers(0, 200), numbers), _big_number
        ),
        "many-elements": Loader(
            "many-elements",
            st.tuples(st.sampled_from(["obstacles", "walls"]), st.integers(400, 30_000)),
            _many_elements,
        ),
        "damaged-rows": Loader(
            "damaged-rows",
            st.tuples(
                st.just(results_db),
                st.integers(0, len(_EDITS) - 1),
                st.sampled_from(_KEYS),
                st.sampled_from(_VALUES),
                st.sampled_from(_COLUMNS),
                st.integers(-5, 5),
            ),
            _damaged_row,
        ),
        "crafted-checkpoints": Loader(
            "crafted-checkpoints",
            st.tuples(st.sampled_from(["pickle", "pickle-in-json", "json", "json", "json"]), json_documents([state])),
            _checkpoint,
        ),
        "crafted-policies": Loader(
            "crafted-policies",
            st.tuples(
                json_documents([_sb3_data()]),
                st.sampled_from(["ok", "pickle", "junk", "object", "wrong-head"]),
                st.integers(1, 16),
            ),
            _policy_zip,
        ),
    }
