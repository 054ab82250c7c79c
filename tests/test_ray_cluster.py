"""`bench` and `train` on a real two-node Ray cluster give what the process backend gives.

The cluster is two Ray nodes (`ray start --head` and `ray start --address ...`, one CPU each) on this machine,
inside a network namespace of their own that has only the loopback interface: Ray otherwise advertises the
machine's outward address, and here every node, the driver and the workers talk over 127.0.0.1 only. The
namespace needs `unshare --net` (root, or user namespaces) and `ip`; without them, or without the ``ray``
extra, the test is skipped with the reason.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import secrets
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

PORT = 6399
BENCH = ["bench", "--arbiters", "idiotypic,random-stimulated", "--seeds", "3", "--motion", "kinematic"]
BENCH += ["--time-limit", "120", "--no-progress", "--workers", "2"]
TRAIN = ["train", "--popsize", "4", "--generations", "2", "--seeds", "2", "--motion", "kinematic"]
TRAIN += ["--holdout-seeds", "0", "--no-progress", "--workers", "2", "--json"]
# the columns that describe the runs, not the machine that ran them
SAME = ("arbiter", "scenario", "settings", "runs", "cycles", "passes", "mean_time_s", "collisions_per_run")
SAME += ("mean_fitness",)

SCRIPT = """
set -eu
ip link set lo up
ray() {{ "{py}" -m ray.scripts.scripts "$@"; }}
cleanup() {{ ray stop --force >/dev/null 2>&1 || true; }}
trap cleanup EXIT
ray start --head --node-ip-address 127.0.0.1 --port {port} --num-cpus 1 --include-dashboard false \
    --disable-usage-stats >ray-head.log 2>&1
ray start --address 127.0.0.1:{port} --node-ip-address 127.0.0.1 --num-cpus 1 --disable-usage-stats \
    >ray-node.log 2>&1
"{py}" - <<'PY' >nodes.json
import json, time, ray
ray.init(address="127.0.0.1:{port}", log_to_driver=False)
for _ in range(60):
    alive = [n for n in ray.nodes() if n["Alive"]]
    if len(alive) == 2:
        break
    time.sleep(0.5)
print(json.dumps({{"nodes": [n["NodeManagerAddress"] for n in alive], "cpus": ray.cluster_resources().get("CPU")}}))
PY
{bench} --backend ray --ray-address 127.0.0.1:{port} --db ray.sqlite --csv ray.csv >bench.log 2>&1
{train} --backend ray --ray-address 127.0.0.1:{port} --out ray-mapping.json >train-ray.json 2>train.log
"""


def _can_isolate() -> str | None:
    if importlib.util.find_spec("ray") is None:
        return "the [ray] extra is not installed"
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "needs unshare and ip (util-linux, iproute2) for a loopback-only network namespace"
    probe = subprocess.run(["unshare", "--net", "true"], capture_output=True, timeout=30)
    if probe.returncode != 0:
        return f"cannot make a network namespace here: {probe.stderr.decode().strip()[:120]}"
    return None


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: row[k] for k in SAME} for row in csv.DictReader(f)]


def _immunav(*args: str) -> str:
    return f'"{sys.executable}" -m immunav.framework.cli ' + " ".join(args)


@pytest.mark.xdist_group("ray")  # one Ray at a time: several on 2 cores starve each other
def test_bench_and_train_on_a_two_node_cluster_equal_the_process_backend(tmp_path):
    reason = _can_isolate()
    if reason:
        pytest.skip(reason)
    token = tmp_path / "ray-token"
    token.write_text(secrets.token_hex(32))
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0"}
    script = SCRIPT.format(py=sys.executable, port=PORT, bench=_immunav(*BENCH), train=_immunav(*TRAIN))
    done = subprocess.run(
        ["unshare", "--net", "bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900
    )
    logs = {p.name: p.read_text()[-2000:] for p in tmp_path.glob("*.log")}
    assert done.returncode == 0, (done.stderr[-2000:], logs)
    cluster = json.loads((tmp_path / "nodes.json").read_text())
    assert cluster == {"nodes": ["127.0.0.1", "127.0.0.1"], "cpus": 2.0}

    local = subprocess.run(
        [sys.executable, "-m", "immunav.framework.cli", *BENCH, "--db", "proc.sqlite", "--csv", "proc.csv"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert local.returncode == 0, local.stderr[-2000:]
    on_ray, on_processes = _rows(tmp_path / "ray.csv"), _rows(tmp_path / "proc.csv")
    assert len(on_ray) == 2 and on_ray == on_processes

    trained = subprocess.run(
        [sys.executable, "-m", "immunav.framework.cli", *TRAIN, "--out", "proc-mapping.json"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert trained.returncode == 0, trained.stderr[-2000:]
    ray_run, proc_run = json.loads((tmp_path / "train-ray.json").read_text()), json.loads(trained.stdout)
    assert ray_run["history"] == proc_run["history"] and len(ray_run["history"]) == 2
    ray_map = json.loads((tmp_path / "ray-mapping.json").read_text())
    proc_map = json.loads((tmp_path / "proc-mapping.json").read_text())
    assert ray_map["paratope"] == proc_map["paratope"]
