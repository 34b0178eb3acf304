"""Fixtures: the magevo CLI binary (for message and run-directory comparisons) and a Ray cluster of
a head and two worker nodes, each its own `ray start --block` process (own session, own ports),
all on 127.0.0.1. Stopped at the end; scripts/test-python.sh also stops them if pytest dies."""

import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def cli():
    """The `magevo` CLI binary (MAGEVO_CLI, or target*/release/magevo)."""
    candidates = [os.environ.get("MAGEVO_CLI")]
    tdir = os.environ.get("CARGO_TARGET_DIR")
    if tdir:
        candidates.append(os.path.join(tdir, "release", "magevo"))
    candidates.append(str(REPO / "target" / "release" / "magevo"))
    for c in candidates:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    pytest.skip("the magevo CLI binary is not built (set MAGEVO_CLI)")


def ray_env(tmp: Path) -> dict:
    env = dict(os.environ)
    env.update(
        RAY_USAGE_STATS_ENABLED="0",
        # Keep every node on 127.0.0.1 (see raynode.py).
        RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0",
        RAY_AUTH_TOKEN_PATH=str(tmp / "auth_token"),
        # Notice a dead node within a few seconds, not half a minute.
        RAY_health_check_period_ms="1000",
        RAY_health_check_timeout_ms="1000",
        RAY_health_check_failure_threshold="3",
    )
    return env


class RayCluster:
    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.env = ray_env(tmp)
        (tmp / "auth_token").write_text(secrets.token_hex(32))
        self.port = free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.procs = []  # (name, Popen)
        self.worker_ports = []  # node manager port of each worker node

    def _start(self, name, args):
        log = open(self.tmp / f"{name}.log", "w")
        p = subprocess.Popen(
            [sys.executable, str(HERE / "raynode.py"), "start", "--block", *args],
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.procs.append((name, p))
        pidfile = os.environ.get("MAGEVO_RAY_PIDFILE")
        if pidfile:
            with open(pidfile, "a") as f:
                f.write(f"{p.pid}\n")
        return p

    def nodes_alive(self) -> int:
        code = (
            "import ray; ray.init(address=%r, log_to_driver=False);"
            "print(sum(1 for n in ray.nodes() if n['Alive']))" % self.address
        )
        r = subprocess.run(
            [sys.executable, "-c", code], env=self.env, capture_output=True, text=True, timeout=60
        )
        try:
            return int(r.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            return 0

    def _wait_nodes(self, n, timeout=90):
        deadline = time.time() + timeout
        while time.time() < deadline:
            for name, p in self.procs:
                if p.poll() is not None:
                    raise RuntimeError(f"ray node {name} exited: {(self.tmp / (name + '.log')).read_text()[-3000:]}")
            if self.nodes_alive() >= n:
                return
            time.sleep(1)
        raise RuntimeError(f"the Ray cluster did not reach {n} nodes in {timeout} s")

    def start(self):
        common = ["--node-ip-address=127.0.0.1", "--object-store-memory=80000000",
                  "--disable-usage-stats"]
        self._start("head", ["--head", f"--port={self.port}", "--num-cpus=0",
                             "--include-dashboard=false", *common])
        self._wait_nodes(1)
        for i in range(2):
            nm, om = free_port(), free_port()
            self.worker_ports.append(nm)
            self._start(f"worker{i}", [f"--address={self.address}", "--num-cpus=1",
                                        f"--node-manager-port={nm}",
                                        f"--object-manager-port={om}", *common])
            self._wait_nodes(2 + i)  # one at a time: simultaneous joins race on this machine
        return self

    def raylet_pid(self, node_manager_port: int):
        for d in os.listdir("/proc"):
            if not d.isdigit():
                continue
            try:
                cmd = open(f"/proc/{d}/cmdline", "rb").read().split(b"\0")
            except OSError:
                continue
            if cmd and cmd[0].endswith(b"raylet") and f"--node_manager_port={node_manager_port}".encode() in cmd:
                return int(d)
        return None

    def stop(self):
        for _, p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for _, p in reversed(self.procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        # `ray start --head` notes its address for `ray.init("auto")`; remove the note if it is ours.
        note = Path("/tmp/ray/ray_current_cluster")
        try:
            if self.address in note.read_text():
                note.unlink()
        except OSError:
            pass
        # Anything a node left behind in its own session.
        for _, p in self.procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


@pytest.fixture(scope="session")
def ray_cluster(tmp_path_factory):
    c = RayCluster(tmp_path_factory.mktemp("ray"))
    try:
        c.start()
        yield c
    finally:
        c.stop()
