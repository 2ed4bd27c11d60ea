"""Free loopback ports, for the tools and the tests that start a lab: one free port, a check
that a port can be bound right now, and a block of consecutive free ports (the lab puts lesson
k's viewer on ``first + k``)."""

from __future__ import annotations

import socket


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port the OS says is free now (bind port 0, read it, close)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def port_bindable(port: int, host: str = "127.0.0.1") -> bool:
    """True when ``host:port`` can be bound and listened on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
            s.listen(1)
        except OSError:
            return False
    return True


def free_port_block(
    n: int, host: str = "127.0.0.1", within: range | None = None, attempts: int = 200
) -> int:
    """The first of ``n`` consecutive free ports: inside ``within`` if given (the lowest such
    block), else OS-assigned (up to ``attempts`` tries)."""
    if within is not None:
        for first in within:
            if first + n <= within.stop and all(port_bindable(first + k, host) for k in range(n)):
                return first
        raise RuntimeError(f"no {n} consecutive free ports in {within.start}-{within.stop - 1}")
    for _ in range(attempts):
        first = free_port(host)
        if first + n <= 65535 and all(port_bindable(first + k, host) for k in range(n)):
            return first
    raise RuntimeError(f"found no block of {n} consecutive free ports on {host}")
