"""UDP endpoints of the league's streams: `udp://HOST:PORT[?interface=ADDRESS]` URLs, receiving
sockets (multicast groups joined on one interface, or unicast), and sending sockets.

A receiving socket is bound to the port with SO_REUSEADDR (and SO_REUSEPORT where the system has
it), so several programs on one machine can listen to the same stream, as at a venue. A
multicast group is joined on the URL's interface (`IP_ADD_MEMBERSHIP`); with no interface the
system picks one (the default route's), which is what a team's machine at a venue wants and what
a test must never do (it joins on 127.0.0.1). Datagrams are read into 64 KiB, the largest a UDP
datagram can be: a real geometry packet is well over 1 KiB.

It knows no message: bytes in, bytes out.
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

DATAGRAM_MAX = 65536


class UrlError(ValueError):
    """A stream URL that cannot be used (the message says why)."""


@dataclass(frozen=True)
class UdpUrl:
    host: str
    port: int
    interface: str | None = None
    """The local address multicast is joined on and sent from; None lets the system choose."""

    @property
    def multicast(self) -> bool:
        return ipaddress.ip_address(self.host).is_multicast

    def __str__(self) -> str:
        query = f"?interface={self.interface}" if self.interface else ""
        return f"udp://{self.host}:{self.port}{query}"


def parse_udp_url(text: str, default_port: int | None = None) -> UdpUrl:
    """`udp://HOST[:PORT][?interface=ADDRESS]`, HOST and ADDRESS as IPv4 addresses."""
    parts = urlsplit(text)
    if parts.scheme != "udp":
        raise UrlError(f"{text!r}: expected udp://HOST:PORT")
    try:
        port = parts.port if parts.port is not None else default_port
    except ValueError:
        raise UrlError(f"{text!r}: the port must be 0..65535") from None
    if not parts.hostname or port is None:
        raise UrlError(f"{text!r}: expected udp://HOST:PORT")
    query = parse_qs(parts.query, keep_blank_values=True)
    unknown = set(query) - {"interface"}
    if unknown:
        raise UrlError(f"{text!r}: unknown setting {sorted(unknown)[0]!r} (have: interface)")
    interface = query.get("interface", [None])[-1] or None
    for name, value in (("host", parts.hostname), ("interface", interface)):
        if value is None:
            continue
        try:
            if ipaddress.ip_address(value).version != 4:
                raise ValueError
        except ValueError:
            raise UrlError(f"{text!r}: the {name} must be an IPv4 address, got {value!r}") from None
    return UdpUrl(parts.hostname, port, interface)


def open_receiver(url: UdpUrl) -> socket.socket:
    """A non-blocking socket receiving `url`'s stream (the group joined on its interface)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        if url.multicast:
            sock.bind(("", url.port))
            membership = socket.inet_aton(url.host) + socket.inet_aton(url.interface or "0.0.0.0")
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
        else:
            sock.bind((url.host, url.port))
        sock.setblocking(False)
    except BaseException:
        sock.close()
        raise
    return sock


def open_sender(url: UdpUrl, bind_host: str = "0.0.0.0", bind_port: int = 0) -> socket.socket:
    """A socket sending to `url` (multicast from its interface, looped back to this machine)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    try:
        if url.multicast:
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            if url.interface:
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(url.interface))
        sock.bind((bind_host, bind_port))
    except BaseException:
        sock.close()
        raise
    return sock


def read_all(sock: socket.socket, limit: int = 1000) -> list[bytes]:
    """Every datagram waiting on a non-blocking socket, up to `limit`."""
    out = []
    while len(out) < limit:
        try:
            data = sock.recv(DATAGRAM_MAX)
        except (BlockingIOError, InterruptedError):
            break
        out.append(data)
    return out
