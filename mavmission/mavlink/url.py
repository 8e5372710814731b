"""MAVLink connection strings, as pymavlink and MAVProxy write them, parsed and checked.

The scheme table lives here alone, so the transport and the CLI agree on what a URL means
without importing each other.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from mavmission.errors import ConnectionStringError

__all__ = ["Endpoint", "parse_url"]


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection string; ``pymavlink`` is what mavutil gets."""

    url: str
    kind: str  # udpin, udpout, tcp, tcpin, serial
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 57600

    @property
    def pymavlink(self) -> str:
        if self.kind == "serial":
            return self.device
        return f"{self.kind}:{self.host}:{self.port}"

    @property
    def listens(self) -> bool:
        return self.kind in ("udpin", "tcpin")


_SCHEMES = {"udp": "udpin", "udpin": "udpin", "udpout": "udpout", "tcp": "tcp", "tcpin": "tcpin"}
_USAGE = (
    "expected udp:HOST:PORT or udpin:HOST:PORT (listen), udpout:HOST:PORT, tcp:HOST:PORT, "
    "tcpin:HOST:PORT, or a serial DEVICE[,BAUD] such as /dev/ttyACM0,57600"
)


def parse_url(url: str) -> Endpoint:
    """Parse a pymavlink/MAVProxy connection string; raise ConnectionStringError if bad.

    >>> parse_url("udpin:127.0.0.1:14550").pymavlink
    'udpin:127.0.0.1:14550'
    >>> parse_url("/dev/ttyUSB0,921600").baud
    921600
    """
    text = url.strip()
    if not text:
        raise ConnectionStringError(f"connection string is empty; {_USAGE}")
    match = re.fullmatch(r"([A-Za-z]+)://(.*)", text)
    if match:
        scheme, rest = match.group(1).lower(), match.group(2)
        hint = {"udp": "udpin", "udpin": "udpin", "tcp": "tcp", "udpout": "udpout"}.get(scheme)
        suggestion = f" (did you mean {hint}:{rest}?)" if hint else ""
        raise ConnectionStringError(
            f"connection string {url!r}: MAVSDK-style '//' URLs are not accepted{suggestion}; "
            f"{_USAGE}"
        )
    head, sep, rest = text.partition(":")
    if sep and head.lower() in _SCHEMES:
        kind = _SCHEMES[head.lower()]
        host, sep2, port_text = rest.rpartition(":")
        if not sep2 or not host:
            raise ConnectionStringError(
                f"connection string {url!r}: {kind} needs HOST:PORT; {_USAGE}"
            )
        if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
            raise ConnectionStringError(
                f"connection string {url!r}: port must be a number 1-65535 (got {port_text!r})"
            )
        return Endpoint(url=text, kind=kind, host=host, port=int(port_text))
    if sep and head.lower() not in ("com",) and not head.startswith("/") and len(head) > 1:
        raise ConnectionStringError(f"connection string {url!r}: unknown scheme {head!r}; {_USAGE}")
    device, comma, baud_text = text.partition(",")
    if not device:
        raise ConnectionStringError(f"connection string {url!r}: missing serial device; {_USAGE}")
    baud = 57600
    if comma:
        if not baud_text.isdigit() or int(baud_text) <= 0:
            raise ConnectionStringError(
                f"connection string {url!r}: baud rate must be a positive number "
                f"(got {baud_text!r})"
            )
        baud = int(baud_text)
    if not (device.startswith("/") or re.fullmatch(r"(?i)com\d+", device)):
        raise ConnectionStringError(
            f"connection string {url!r}: {device!r} is neither a known scheme nor a serial "
            f"device path; {_USAGE}"
        )
    return Endpoint(url=text, kind="serial", device=device, baud=baud)
