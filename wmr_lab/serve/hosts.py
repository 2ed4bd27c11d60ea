"""This machine's addresses: what ``Host`` a lab answers to, and which URL it prints.

A lab bound to one address answers to that address (plus ``localhost`` / ``127.0.0.1`` on the
default loopback). A lab bound to every address (``0.0.0.0``, or ``::``) answers to the
machine's own addresses and names only, so DNS rebinding (``Host: evil.example``) is refused
there too; it prints the machine's LAN address, the one a student's browser can reach.

The addresses are read locally (interface table, ``/proc/net/if_inet6``, the host name's
resolution in ``/etc/hosts``); nothing is sent on the network.
"""

from __future__ import annotations

import contextlib
import ipaddress
import socket
import struct
import sys

__all__ = [
    "ANY_ADDRESSES",
    "allowed_hosts",
    "bindable",
    "family_of",
    "lan_address",
    "machine_addresses",
    "public_host",
    "url_host",
]

ANY_ADDRESSES = ("0.0.0.0", "::", "")
_SIOCGIFADDR = 0x8915  # Linux: an interface's IPv4 address


def family_of(host: str) -> socket.AddressFamily:
    """AF_INET6 for an IPv6 literal, AF_INET otherwise (names resolve to IPv4 here)."""
    try:
        return socket.AF_INET6 if ipaddress.ip_address(host).version == 6 else socket.AF_INET
    except ValueError:
        return socket.AF_INET


def bindable(host: str, port: int) -> bool:
    """True when ``host:port`` can be bound now (IPv4 or IPv6; port 0: the address exists)."""
    try:
        with socket.socket(family_of(host), socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((host, port))
    except OSError:
        return False
    return True


def url_host(address: str) -> str:
    """``address`` as it appears in a URL or a ``Host`` header (IPv6 in brackets)."""
    return f"[{address}]" if ":" in address and not address.startswith("[") else address


def _interface_ipv4() -> set[str]:
    found: set[str] = set()
    if not sys.platform.startswith("linux"):
        return found
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on Linux
        return found
    with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _index, name in socket.if_nameindex():
            try:
                packed = fcntl.ioctl(
                    s.fileno(), _SIOCGIFADDR, struct.pack("256s", name.encode()[:15])
                )
            except OSError:  # an interface without an IPv4 address
                continue
            found.add(socket.inet_ntoa(packed[20:24]))
    return found


def _interface_ipv6() -> set[str]:
    found: set[str] = set()
    try:
        with open("/proc/net/if_inet6", encoding="ascii") as f:
            lines = f.read().splitlines()
    except OSError:
        return found
    for line in lines:
        fields = line.split()
        if fields and len(fields[0]) == 32:
            with contextlib.suppress(ValueError):
                found.add(str(ipaddress.IPv6Address(bytes.fromhex(fields[0]))))
    return found


def _resolved(name: str) -> set[str]:
    try:
        infos = socket.getaddrinfo(name, None, proto=socket.IPPROTO_TCP)
    except (OSError, UnicodeError):
        return set()
    return {str(info[4][0]).split("%")[0] for info in infos}


def machine_addresses() -> set[str]:
    """Every IP address of this machine (IPv4 and IPv6, loopback included), as text."""
    addresses = {"127.0.0.1", "::1"} | _interface_ipv4() | _interface_ipv6()
    addresses |= _resolved(socket.gethostname())
    return addresses


def machine_names() -> set[str]:
    """This machine's own names (``localhost``, its host name and fully qualified name)."""
    names = {"localhost"}
    for name in (socket.gethostname(), socket.getfqdn()):
        if name:
            names.add(name.lower())
    return names


def allowed_hosts(
    host: str, port: int, *, addresses: set[str] | None = None, names: set[str] | None = None
) -> list[str]:
    """The ``Host`` header values a lab bound to ``host:port`` answers to (lowercase).

    Bound to every address (``0.0.0.0``: the IPv4 ones; ``::``: all of them): the machine's
    addresses and names. Bound to the default loopback: that address, ``localhost`` and
    ``127.0.0.1``. Bound to any other address: that address only.
    """
    if host in ANY_ADDRESSES:
        pool = machine_addresses() if addresses is None else set(addresses)
        if host == "0.0.0.0":
            pool = {a for a in pool if family_of(a) == socket.AF_INET}
        hosts = {url_host(a) for a in pool} | (machine_names() if names is None else set(names))
    elif host in ("127.0.0.1", "localhost", "::1"):
        hosts = {url_host(host), "localhost", "127.0.0.1"}
    else:
        hosts = {url_host(host)}
    hosts = {h.lower() for h in hosts}
    return sorted(hosts) + sorted(f"{h}:{port}" for h in hosts)


def _rank(address: str) -> tuple[int, int]:
    ip = ipaddress.ip_address(address)
    if ip.is_loopback or ip.is_unspecified or ip.is_multicast:
        kind = 9
    elif ip.is_link_local:
        kind = 5  # an IPv6 fe80:: address needs a zone: not a URL a browser takes
    elif ip.is_private:
        kind = 0  # a LAN address
    else:
        kind = 1
    return kind, 0 if ip.version == 4 else 1


def lan_address(addresses: set[str] | None = None) -> str | None:
    """The address students on the LAN reach this machine at: a private IPv4 address first,
    then any other routable one; None if the machine has only loopback."""
    pool = machine_addresses() if addresses is None else addresses
    candidates = sorted((a for a in pool if _rank(a)[0] < 5), key=lambda a: (_rank(a), a))
    return candidates[0] if candidates else None


def public_host(host: str, addresses: set[str] | None = None) -> str:
    """The host part of the URLs to print for a lab bound to ``host`` (bracketed for IPv6):
    the bound address itself, or the LAN address when bound to every address."""
    if host in ANY_ADDRESSES:
        pool = machine_addresses() if addresses is None else set(addresses)
        if host == "0.0.0.0":
            pool = {a for a in pool if family_of(a) == socket.AF_INET}
        found = lan_address(pool)
        return "127.0.0.1" if found is None else url_host(found)
    return url_host(host)
