"""Is a Ray head listening where ``--ray ADDRESS`` points? Asked before ``ray.init``.

``ray.init(address="host:port")`` on an address where nothing answers does not fail: it
retries its connection to the cluster's control store for minutes, logging a warning
every few seconds. A mistyped address is a user's mistake and gets a one-line error at
once instead (:func:`check_ray_address`).
"""

from __future__ import annotations

import socket

from core.errors import ConfigError

#: addresses Ray resolves itself (a new local instance; the cluster recorded on this machine)
_RESOLVED_BY_RAY = ("local", "auto")


def ray_host_port(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of a ``host:port`` or ``ray://host:port`` address (IPv6 hosts in
    brackets), ``None`` for ``local`` and ``auto``; else a one-line :class:`ConfigError`."""
    text = address.strip()
    if text in _RESOLVED_BY_RAY:
        return None
    rest = text.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    host = host.removeprefix("[").removesuffix("]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(
            f"--ray {address!r}: expected HOST:PORT, ray://HOST:PORT, 'local' or 'auto'"
        )
    return host, int(port)


def check_ray_address(address: str, timeout_s: float = 5.0) -> None:
    """A one-line :class:`ConfigError` unless something accepts a TCP connection at the
    address within ``timeout_s`` seconds (``local`` and ``auto`` are left to Ray)."""
    target = ray_host_port(address)
    if target is None:
        return
    try:
        with socket.create_connection(target, timeout=timeout_s):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        if isinstance(exc, TimeoutError | socket.timeout):
            reason = f"no answer within {timeout_s:g} s"
        raise ConfigError(
            f"--ray {address}: no Ray head answers there ({reason}); start one with "
            "`ray start --head`, or use --ray local to start one on this machine"
        ) from None
