"""Loopback endpoints for the SSL tests: a free UDP port, a multicast group joined and sent on
127.0.0.1 only (never another interface), and wrapper/referee packets built with our classes."""

import socket

from host_ai.ssl.udp import UdpUrl, open_sender


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def loopback_group(group: str, port: int | None = None) -> UdpUrl:
    return UdpUrl(group, port or free_udp_port(), interface="127.0.0.1")


class LoopbackSender:
    """Sends datagrams to a loopback multicast group (IP_MULTICAST_IF 127.0.0.1)."""

    def __init__(self, url: UdpUrl) -> None:
        assert url.interface == "127.0.0.1"
        self.url = url
        self.sock = open_sender(url, bind_host="127.0.0.1")

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, (self.url.host, self.url.port))

    def close(self) -> None:
        self.sock.close()
