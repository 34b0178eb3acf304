"""The Ray executor: each batch of evaluations as Ray tasks of one CPU each.

The loop stays in the driver (the Rust `magevo_run::optimize` with its run directory and
checkpoint, or `magevo_run::verify`); its executor calls `RayDispatcher.__call__` once per batch
(a generation, or a verification's simulations) with the problem described as JSON. Every task
calls the compiled core in its worker (`_core.evaluate_remote`), which rebuilds the problem from
the description (once per worker and description) and evaluates one candidate; the description
is put into the object store once per distinct description. Results come back in candidate
order, so a run on Ray writes the same files as one on the local executor. A task whose worker
dies is retried (`max_retries`), so a lost worker or node costs a retry, not the run.
"""

from __future__ import annotations

import atexit
import os
import secrets
import tempfile
import time
from typing import Optional

import ray

from . import _core
from ._core import MagevoError


@ray.remote(num_cpus=1)
def _evaluate_task(description: str, x: list):
    return _core.evaluate_remote(description, x)


def connect(address: Optional[str] = None) -> None:
    """Connects to the Ray cluster at `address` ("auto": the one `ray start` made on this
    machine; None: RAY_ADDRESS, or else a new local cluster that lives as long as this process),
    unless already connected."""
    if ray.is_initialized():
        return
    if address is None and not os.environ.get("RAY_ADDRESS"):
        # A private local cluster: Ray's token authentication needs a token; without one of the
        # user's, make a throw-away one for this process's cluster.
        default = os.path.expanduser("~/.ray/auth_token")
        if not os.environ.get("RAY_AUTH_TOKEN_PATH") and not os.path.exists(default):
            fd, path = tempfile.mkstemp(prefix="magevo-ray-token-")
            with os.fdopen(fd, "w") as f:
                f.write(secrets.token_hex(32))
            os.environ["RAY_AUTH_TOKEN_PATH"] = path
            atexit.register(lambda: os.path.exists(path) and os.remove(path))
    # None: RAY_ADDRESS, else always a new local cluster ("local"), never a stale `ray start` one.
    if address is None and not os.environ.get("RAY_ADDRESS"):
        address = "local"
    try:
        ray.init(address=address, log_to_driver=False, configure_logging=False)
    except Exception as e:  # Ray raises many kinds; the user needs the address and the reason
        where = address or os.environ.get("RAY_ADDRESS") or "a new local cluster"
        raise MagevoError(f"cannot connect to the Ray cluster ({where}): {e}") from e


class RayDispatcher:
    """Dispatches a batch as Ray tasks and gathers the results in candidate order."""

    def __init__(self, max_retries: int = 3, poll_s: float = 0.2):
        # The last description and its object reference (a run sends the same one every generation).
        self._description = (None, None)
        self._task = _evaluate_task.options(max_retries=max_retries, retry_exceptions=False)
        self._poll_s = poll_s
        #: (candidates, seconds from the first submission to the last result) per call.
        self.timings: list = []

    def workers(self) -> int:
        """The cluster's CPUs (one evaluation runs on each)."""
        return max(1, int(ray.cluster_resources().get("CPU", 1)))

    def __call__(self, description: str, candidates: list, cancel=None):
        start = time.perf_counter()
        if self._description[0] != description:
            self._description = (description, ray.put(description))
        ref = self._description[1]
        refs = [self._task.remote(ref, x) for x in candidates]
        pending = list(refs)
        while pending:
            _, pending = ray.wait(pending, num_returns=len(pending), timeout=self._poll_s)
            if pending and cancel is not None and cancel.is_set():
                for r in pending:
                    ray.cancel(r)
                return None
        results = ray.get(refs)
        self.timings.append((len(candidates), time.perf_counter() - start))
        return results
