"""`host:port` as the frames travel over UDP: the daemon's `output.udp` destinations and
`mocap receive --udp`. One parser for both sides (pure, no name resolution)."""
from __future__ import annotations


def split_host_port(text) -> tuple[str, int]:
    """`"host:port"` -> (host, port); brackets around an IPv6 host (`[::1]:9000`) are removed.
    ValueError unless it is a non-empty host and a port in 1..65535."""
    if not isinstance(text, str) or ":" not in text:
        raise ValueError(f"{text!r}: expected HOST:PORT")
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{text!r}: expected HOST:PORT")
    return host.strip("[]"), int(port)
