"""Connecting to Ray: a small local instance by default, or an existing cluster by address.

``--address`` is checked before anything is started: ``auto``, ``HOST:PORT`` (a cluster's GCS
address, as ``ray start --head`` prints) or ``ray://HOST:PORT`` (Ray Client). A cluster that
cannot be reached is a ``ValueError`` naming the address.
"""

from __future__ import annotations

import os
import re
import socket
from typing import Any

#: The local Ray of this machine: 2 CPUs, no dashboard, a small object store (bytes).
LOCAL_CPUS = 2
LOCAL_OBJECT_STORE_BYTES = 200 * 1024 * 1024

_HOST_PORT = re.compile(r"^(ray://)?[A-Za-z0-9._-]+:\d{1,5}$")


def check_address(address: str | None) -> None:
    """``ValueError`` unless ``address`` is ``None``, ``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``."""
    if address is None or address == "auto":
        return
    if not _HOST_PORT.match(address) or not 0 < int(address.rsplit(":", 1)[1]) < 65536:
        raise ValueError(f"--address {address!r}: use auto, HOST:PORT or ray://HOST:PORT (a running Ray cluster)")


def probe(address: str, timeout: float = 5.0) -> None:
    """``ValueError`` unless something accepts TCP connections at ``HOST:PORT`` (``ray://`` too).

    Ray's own connect retries an unreachable GCS for minutes; this fails in seconds.
    """
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as error:
        raise ValueError(f"--address {address!r}: no Ray cluster reachable there ({error})") from None


def connect(address: str | None, *, num_cpus: int = LOCAL_CPUS, quiet: bool = True) -> dict[str, Any]:
    """Start a local Ray (``address=None``) or connect to the cluster at ``address``.

    Returns:
        ``ray.cluster_resources()`` of the instance now connected.

    Raises:
        ValueError: ``address`` is malformed or no cluster answers there.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # Ray would otherwise report usage over the network
    import ray

    check_address(address)
    if ray.is_initialized():
        return dict(ray.cluster_resources())
    common: dict[str, Any] = {"log_to_driver": not quiet, "logging_level": "ERROR" if quiet else "INFO"}
    if address is None:
        ray.init(
            address="local",  # a new instance, even where a stopped cluster left its address file
            num_cpus=num_cpus,
            include_dashboard=False,
            object_store_memory=LOCAL_OBJECT_STORE_BYTES,
            **common,
        )
    else:
        if address != "auto":
            probe(address)
        try:
            ray.init(address=address, **common)
        except (ConnectionError, RuntimeError, TimeoutError, OSError, ValueError) as error:
            first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
            raise ValueError(f"--address {address!r}: no Ray cluster reachable there ({first})") from None
    return dict(ray.cluster_resources())


def disconnect() -> None:
    """Leave Ray (stops a local instance; a cluster keeps running)."""
    import ray

    if ray.is_initialized():
        ray.shutdown()
