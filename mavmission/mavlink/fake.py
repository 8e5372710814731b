"""A loopback fake autopilot: the :class:`~mavmission.mavlink.vehicle.Vehicle` on a real socket.

One background thread owns the socket (``udpin``, ``udpout`` or ``tcpin`` on 127.0.0.1 only),
sends HEARTBEAT about once a second, passes every decoded packet through a seeded
:class:`~mavmission.mavlink.faults.FaultLine` (both directions), feeds the vehicle state machine and
sends what it answers to every ground station it has heard. It drops garbage, truncated
frames, messages for other system ids and, when a signing key is set, unsigned packets.
It stops by itself after ``timeout_s``.

In-process use (tests, the demo)::

    with FakeAutopilot(flavour="px4", loss=0.1, seed=1, timeout_s=60) as fake:
        fake.start("udpin:127.0.0.1:0")
        upload_somehow(fake.url_for_client)
        fake.wait_for(lambda f: len(f.stored()) == 10, timeout=10)

As a separate process: :func:`spawn_fake_autopilot` runs ``python -m mavmission
fake-autopilot`` and waits for its ``listening on`` line.
"""

from __future__ import annotations

import contextlib
import dataclasses
import ipaddress
import json
import logging
import math
import os
import re
import selectors
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from mavmission.atomic import write_text_atomic
from mavmission.errors import ConnectionStringError, MissionFileError
from mavmission.mavlink.faults import FaultLine, FaultSpec
from mavmission.mavlink.signing import load_signing_key
from mavmission.mavlink.vehicle import Vehicle, VehicleConfig
from mavmission.mission.items import WIRE_FIELDS, MissionItem, MissionType

__all__ = [
    "FakeAutopilot",
    "FakeProcess",
    "FakeUrl",
    "load_signing_key",
    "parse_fake_url",
    "read_store",
    "spawn_fake_autopilot",
]

_SCHEMES = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcpin": "tcpin"}
_CLIENT_SCHEME = {"udpin": "udpout", "udpout": "udpin", "tcpin": "tcp"}
#: Signing timestamps count 10 us units from 2015-01-01.
_SIGNING_EPOCH = 1420070400
_MAX_PEERS = 32
_STORE_FORMAT = "mavmission-fake-store"
_ITEM_FIELDS = list(WIRE_FIELDS)  # what the wire carries; file annotations never arrive
_log = logging.getLogger("mavmission.fake")
_READY = re.compile(r"listening on (\w+):([\d.]+):(\d+)")


@dataclass(frozen=True)
class FakeUrl:
    """Where the fake listens or sends: scheme ``udpin``/``udpout``/``tcpin``, host, port."""

    scheme: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}:{self.host}:{self.port}"


def parse_fake_url(url: str) -> FakeUrl:
    """Parse ``udpin:127.0.0.1:PORT`` and friends; refuse anything that is not loopback."""
    text = url.strip()
    scheme, sep, rest = text.partition(":")
    rest = rest.removeprefix("//")
    host, sep2, port_text = rest.rpartition(":")
    if not sep or not sep2 or scheme.lower() not in _SCHEMES:
        raise ConnectionStringError(
            f"fake-autopilot URL {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT "
            "or tcpin:HOST:PORT"
        )
    scheme = _SCHEMES[scheme.lower()]
    host = "127.0.0.1" if host in ("", "localhost") else host
    try:
        loopback = (
            ipaddress.ip_address(host).is_loopback and ipaddress.ip_address(host).version == 4
        )
    except ValueError:
        loopback = False
    if not loopback:
        raise ConnectionStringError(
            f"fake-autopilot URL {url!r}: host {host!r} is not an IPv4 loopback address; "
            "the fake autopilot only talks on 127.0.0.1"
        )
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535 or (port == 0 and scheme == "udpout"):
        raise ConnectionStringError(
            f"fake-autopilot URL {url!r}: port {port_text!r} must be 1..65535"
            + ("" if scheme == "udpout" else " (or 0 for a free port)")
        )
    return FakeUrl(scheme, host, port)


def _item_to_json(item: MissionItem) -> dict[str, Any]:
    out: dict[str, Any] = {name: getattr(item, name) for name in _ITEM_FIELDS}
    for key, value in out.items():
        if isinstance(value, float) and math.isnan(value):
            out[key] = None  # JSON has no NaN; null means "unset" as on the wire
    return out


def _item_from_json(raw: Any, where: str) -> MissionItem:
    if not isinstance(raw, dict) or set(raw) != set(_ITEM_FIELDS):
        raise MissionFileError(f"{where}: expected an object with fields {', '.join(_ITEM_FIELDS)}")
    values: dict[str, Any] = {}
    for name in _ITEM_FIELDS:
        value = raw[name]
        is_float = MissionItem.__dataclass_fields__[name].type == "float"
        if value is None and is_float:
            value = math.nan
        ok = isinstance(value, int | float) if is_float else isinstance(value, int)
        if not ok or isinstance(value, bool):
            raise MissionFileError(f"{where}.{name}: expected a number, got {value!r}")
        values[name] = float(value) if is_float else value
    return MissionItem(**values)


def read_store(path: str | os.PathLike[str]) -> dict[int, list[MissionItem]]:
    """Read a ``--store`` JSON file back (what the fake held when it last changed)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise MissionFileError(f"{path}: cannot read fake-autopilot store: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != _STORE_FORMAT:
        raise MissionFileError(f"{path}: format: expected {_STORE_FORMAT!r}")
    lists: dict[int, list[MissionItem]] = {}
    for t in MissionType:
        key = t.name.lower()
        raw = data.get(key, [])
        if not isinstance(raw, list):
            raise MissionFileError(f"{path}: {key}: expected a list, got {raw!r}")
        lists[t] = [_item_from_json(r, f"{path}: {key}[{i}]") for i, r in enumerate(raw)]
    return lists


def _store_text(vehicle: Vehicle) -> str:
    data: dict[str, Any] = {
        "format": _STORE_FORMAT,
        "version": 1,
        "flavour": vehicle.config.flavour,
        "sysid": vehicle.config.sysid,
    }
    for t in MissionType:
        data[t.name.lower()] = [_item_to_json(i) for i in vehicle.stored(t)]
    return json.dumps(data, indent=1) + "\n"


#: The store is written once no packet has come for this long after a change: a write
#: (about 0.6 ms with its fsync) in the middle of an exchange would sit in the ground
#: station's round trip when both share a CPU.
SAVE_WHEN_QUIET_S = 0.005


class _Peer:
    """A ground station we have heard: its own parser (per-stream buffer and signing)."""

    def __init__(self, parser: Any, sock: socket.socket | None = None) -> None:
        self.parser = parser
        self.sock = sock  # TCP connection; None for UDP
        self.valid = False


class FakeAutopilot:
    """The fake autopilot in a background thread. See the module docstring."""

    def __init__(
        self,
        *,
        flavour: str = "px4",
        sysid: int = 1,
        capacity: int | None = None,
        fence_capacity: int = 64,
        rally_capacity: int = 32,
        loss: float = 0.0,
        dup: float = 0.0,
        reorder: float = 0.0,
        delay_ms: float = 0.0,
        seed: int = 0,
        signing_key: bytes | None = None,
        store: str | os.PathLike[str] | None = None,
        timeout_s: float | None = None,
        heartbeat_interval_s: float = 1.0,
        silent_after: int | None = None,
        nack: int | None = None,
        nack_seq: int | None = None,
        early_ack: bool = False,
        unsupported_commands: Sequence[int] = (),
        retry_interval_s: float | None = None,
        max_retries: int | None = None,
        statustext_after_upload: str | None = None,
        duplicates: str | None = None,
        home: tuple[float, float, float] | None = None,
        abandon_download: int | None = None,
        boot_s: float = 0.0,
    ) -> None:
        self.config = VehicleConfig(
            flavour=flavour,
            sysid=sysid,
            capacity=capacity,
            fence_capacity=fence_capacity,
            rally_capacity=rally_capacity,
            retry_interval_s=retry_interval_s,
            max_retries=max_retries,
            silent_after=silent_after,
            nack=nack,
            nack_seq=nack_seq,
            early_ack=early_ack,
            unsupported_commands=frozenset(unsupported_commands),
            statustext_after_upload=statustext_after_upload,
            duplicates=duplicates,
            abandon_download=abandon_download,
            boot_s=boot_s,
        )
        if home is not None:
            self.config = dataclasses.replace(self.config, home=home)
        self.faults = FaultSpec(loss=loss, dup=dup, reorder=reorder, delay_ms=delay_ms, seed=seed)
        if signing_key is not None and len(signing_key) != 32:
            raise ValueError(f"signing key must be 32 bytes, got {len(signing_key)}")
        if timeout_s is not None and timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.signing_key = signing_key
        self.store_path = Path(store) if store is not None else None
        self.timeout_s = timeout_s
        self.heartbeat_interval_s = heartbeat_interval_s
        self._vehicle = Vehicle(self.config)
        if self.store_path is not None and self.store_path.exists():
            self._vehicle.load(read_store(self.store_path))
        self._saved_generation = -1  # write the store once at start, then on every change
        self._inbound: FaultLine[Any] = self.faults.line("to-vehicle")
        self._outbound: FaultLine[bytes] = self.faults.line("from-vehicle")
        self._mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=self.config.compid)
        if signing_key is not None:
            self._setup_signing(self._mav)
            self._mav.signing.sign_outgoing = True
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        self._remote: tuple[str, int] | None = None
        self._peers: dict[Any, _Peer] = {}
        self._wake_r, self._wake_w = socket.socketpair()
        self._next_heartbeat = 0.0
        self.url: FakeUrl | None = None
        self.stats: dict[str, int] = {
            "packets_in": 0,
            "packets_out": 0,
            "bad_data": 0,
            "unsigned_dropped": 0,
            "other_sysid": 0,
            "handler_errors": 0,
        }
        #: The last message that made the vehicle raise (dropped; see stats["handler_errors"]).
        self.last_handler_error = ""
        self.error: BaseException | None = None

    # ------------------------------------------------------------------ lifecycle

    def start(self, url: str = "udpin:127.0.0.1:0") -> FakeUrl:
        """Open the socket (port 0: a free one) and start the thread; returns the bound URL."""
        if self._thread is not None:
            raise RuntimeError("FakeAutopilot already started")
        where = parse_fake_url(url)
        if where.scheme == "tcpin":
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((where.host, where.port))
            sock.listen(8)
        else:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            if where.scheme == "udpin":
                sock.bind((where.host, where.port))
            else:
                sock.bind(("127.0.0.1", 0))
                self._remote = (where.host, where.port)
        sock.setblocking(False)
        self._sock = sock
        port = where.port if where.scheme == "udpout" else sock.getsockname()[1]
        self.url = FakeUrl(where.scheme, where.host, port)
        self._save()
        self._thread = threading.Thread(target=self._run, name="fake-autopilot", daemon=True)
        self._thread.start()
        return self.url

    @property
    def port(self) -> int:
        if self.url is None:
            raise RuntimeError("FakeAutopilot not started")
        return self.url.port

    @property
    def url_for_client(self) -> str:
        """The pymavlink-style URL a ground station uses to reach this fake."""
        if self.url is None:
            raise RuntimeError("FakeAutopilot not started")
        return f"{_CLIENT_SCHEME[self.url.scheme]}:{self.url.host}:{self.url.port}"

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def request_stop(self) -> None:
        """Ask the thread to stop without waiting (safe from a signal handler)."""
        self._stop.set()
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread, close the socket and write the store one last time."""
        self.request_stop()
        if self._thread is not None:
            self._thread.join(timeout)
        if not self.running:
            self._wake_w.close()
            if self._thread is None:  # never started: the thread did not close these
                self._wake_r.close()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the fake has stopped (its own timeout or :meth:`stop`); True if it has."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def __enter__(self) -> FakeAutopilot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ state, thread-safe

    def stored(self, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
        """What the vehicle holds, exactly as uploaded (ArduPilot flavour: seq 0 as sent)."""
        with self._cond:
            return self._vehicle.stored(mission_type)

    def downloadable(self, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
        """What a download returns (ArduPilot flavour: home at seq 0)."""
        with self._cond:
            return self._vehicle.downloadable(mission_type)

    @property
    def current_seq(self) -> int:
        with self._cond:
            return self._vehicle.current_seq

    @property
    def vehicle_stats(self) -> dict[str, int]:
        with self._cond:
            return dict(self._vehicle.stats)

    def wait_for(self, predicate: Callable[[FakeAutopilot], bool], timeout: float) -> bool:
        """Wait until ``predicate(self)`` holds, re-checked whenever the vehicle handled input."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                if predicate(self):
                    return True
                left = deadline - time.monotonic()
                if left <= 0 or not self.running:
                    return bool(predicate(self))
                self._cond.wait(left)

    # ------------------------------------------------------------------ the thread

    def _setup_signing(self, mav: Any) -> None:
        mav.signing.secret_key = self.signing_key
        mav.signing.link_id = 0
        mav.signing.timestamp = int((time.time() - _SIGNING_EPOCH) * 100_000)
        # Like ArduPilot, only RADIO_STATUS may arrive unsigned.
        mav.signing.allow_unsigned_callback = lambda _mav, msg_id: (
            msg_id == mavlink2.MAVLINK_MSG_ID_RADIO_STATUS
        )

    def _new_parser(self) -> Any:
        parser = mavlink2.MAVLink(None, srcSystem=self.config.sysid)
        parser.robust_parsing = True
        if self.signing_key is not None:
            self._setup_signing(parser)
        return parser

    def _run(self) -> None:
        sock = self._sock
        assert sock is not None
        sel = selectors.DefaultSelector()
        sel.register(sock, selectors.EVENT_READ, "main")
        sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        start = time.monotonic()
        deadline = start + self.timeout_s if self.timeout_s is not None else math.inf
        self._next_heartbeat = start
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if now >= deadline:
                    break
                self._pump(now)
                with self._cond:
                    vehicle_due = self._vehicle.next_deadline()
                times = [deadline, self._next_heartbeat]
                times += [t for t in (vehicle_due, self._inbound.next_due()) if t is not None]
                times += [t for t in (self._outbound.next_due(),) if t is not None]
                wait = max(0.0, min(times) - time.monotonic())
                save = self._save_pending()
                if save:
                    wait = min(wait, SAVE_WHEN_QUIET_S)
                events = sel.select(min(wait, 3600.0))
                if save and not events:
                    self._save()  # re-checks under the lock
                for key, _ in events:
                    if key.data == "wake":
                        with contextlib.suppress(OSError):
                            self._wake_r.recv(64)
                        continue
                    self._readable(key, sel)
        except BaseException as exc:  # surfaced to the owner; the thread must not die silently
            self.error = exc
            raise
        finally:
            sel.close()
            for peer in self._peers.values():
                if peer.sock is not None:
                    peer.sock.close()
            sock.close()
            self._wake_r.close()
            self._save(force=True)
            with self._cond:
                self._cond.notify_all()

    def _pump(self, now: float) -> None:
        """Feed due inbound packets to the vehicle, fire its timers, send due outbound ones."""
        if now >= self._next_heartbeat:
            with self._cond:
                periodic = self._vehicle.periodic()
            self._emit(periodic, now)
            self._next_heartbeat = now + self.heartbeat_interval_s
        for msg in self._inbound.due(now):
            with self._cond:
                try:
                    out = self._vehicle.handle(msg, now)
                except Exception as exc:  # a bug; one hostile packet must not end the vehicle
                    out = []
                    self._handler_error(msg, exc)
                self._cond.notify_all()
            self._emit(out, now)
        with self._cond:
            out = self._vehicle.tick(now)
        self._emit(out, now)
        for data in self._outbound.due(now):
            self._send(data)

    def _handler_error(self, msg: Any, exc: Exception) -> None:
        """Count and log an exception from handling one message, then drop the message."""
        self.stats["handler_errors"] += 1
        self.last_handler_error = f"{msg.get_type()}: {type(exc).__name__}: {exc}"
        _log.warning("dropped a message the vehicle could not handle: %s", self.last_handler_error)

    def _emit(self, messages: list[Any], now: float) -> None:
        for msg in messages:
            try:
                data = msg.pack(self._mav)
            except Exception as exc:  # e.g. a value a loaded store holds that cannot be sent
                self._handler_error(msg, exc)
                continue
            self._mav.seq = (self._mav.seq + 1) % 256
            self._outbound.submit(data, now)
        for data in self._outbound.due(now):
            self._send(data)

    def _send(self, data: bytes) -> None:
        sock = self._sock
        assert sock is not None
        self.stats["packets_out"] += 1
        if self.url is not None and self.url.scheme == "tcpin":
            for key, peer in list(self._peers.items()):
                if peer.sock is None:
                    continue
                try:
                    peer.sock.sendall(data)
                except OSError:
                    peer.sock.close()
                    del self._peers[key]
            return
        targets = [self._remote] if self._remote is not None else []
        if self._remote is None:
            targets = [addr for addr, peer in self._peers.items() if peer.valid]
        for addr in targets:
            with contextlib.suppress(OSError):  # a gone peer's ICMP error, a full buffer
                sock.sendto(data, addr)

    def _readable(self, key: selectors.SelectorKey, sel: selectors.BaseSelector) -> None:
        sock: socket.socket = key.fileobj  # type: ignore[assignment]
        if key.data == "main" and self.url is not None and self.url.scheme == "tcpin":
            conn, addr = sock.accept()
            conn.setblocking(True)
            conn.settimeout(2.0)
            self._peers[addr] = _Peer(self._new_parser(), conn)
            self._peers[addr].valid = True
            self._next_heartbeat = time.monotonic()
            sel.register(conn, selectors.EVENT_READ, ("tcp", addr))
            return
        if isinstance(key.data, tuple):  # a TCP connection
            addr = key.data[1]
            try:
                data = sock.recv(65536)
            except OSError:
                data = b""
            if not data:
                sel.unregister(sock)
                sock.close()
                self._peers.pop(addr, None)
                return
            self._receive(self._peers[addr], data, stream=True)
            return
        while True:  # UDP: drain every datagram that is waiting
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable from a ground station that left
                continue
            peer = self._peers.get(addr)
            if peer is None:
                if len(self._peers) >= _MAX_PEERS:  # forget senders of garbage first
                    silent = [a for a, p in self._peers.items() if not p.valid]
                    del self._peers[silent[0] if silent else next(iter(self._peers))]
                peer = self._peers[addr] = _Peer(self._new_parser())
            self._receive(peer, data, stream=False)

    def _receive(self, peer: _Peer, data: bytes, *, stream: bool) -> None:
        parser = peer.parser
        rejected_before = parser.signing.reject_count + parser.signing.badsig_count
        try:
            messages = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises odd things on hostile input; drop the datagram
            messages = []
            self.stats["bad_data"] += 1
        if not stream:
            # One datagram is whole packets; a truncated one must not swallow the next.
            parser.buf = bytearray()
            parser.buf_index = 0
            parser.expected_length = mavlink2.HEADER_LEN_V1 + 2
        rejected = parser.signing.reject_count + parser.signing.badsig_count - rejected_before
        self.stats["unsigned_dropped"] += rejected
        now = time.monotonic()
        if rejected and not peer.valid:
            # Like a real autopilot, learn the UDP peer from any well-formed MAVLink packet,
            # signed or not: its (signed) heartbeats then tell an unsigned ground station
            # that a key is needed, instead of leaving it to time out in silence.
            peer.valid = True
            self._next_heartbeat = now
        for msg in messages:
            kind = msg.get_type()
            if kind in ("BAD_DATA", "UNKNOWN") or kind.startswith("UNKNOWN"):
                if kind == "BAD_DATA" and "signature" in str(getattr(msg, "reason", "")):
                    continue  # already counted as unsigned_dropped
                self.stats["bad_data"] += 1
                continue
            self.stats["packets_in"] += 1
            if not peer.valid:  # a new ground station: greet it at once, not in up to 1 s
                peer.valid = True
                self._next_heartbeat = now
            target = getattr(msg, "target_system", None)
            if target is not None and target not in (0, self.config.sysid):
                self.stats["other_sysid"] += 1
                continue
            self._inbound.submit(msg, now)
        self._pump(now)

    def _unsaved(self, *, force: bool = False) -> bool:
        """Whether the store is due: the lists changed since the last write, and no upload
        is under way unless ``force`` (at stop), since the ArduPilot flavour changes its
        list with every item. The caller holds ``self._cond``."""
        if self._vehicle.generation == self._saved_generation:
            return False
        return force or not self._vehicle.busy

    def _save_pending(self) -> bool:
        if self.store_path is None:
            return False
        with self._cond:
            return self._unsaved()

    def _save(self, *, force: bool = False) -> None:
        """Write the store when it is due (see :meth:`_unsaved`)."""
        if self.store_path is None:
            return
        with self._cond:
            if not self._unsaved(force=force):
                return
            text = _store_text(self._vehicle)
            generation = self._vehicle.generation
        write_text_atomic(self.store_path, text)
        self._saved_generation = generation


# ---------------------------------------------------------------------- subprocess helper


@dataclass
class FakeProcess:
    """A fake autopilot running as ``python -m mavmission fake-autopilot``."""

    process: subprocess.Popen[str]
    url: FakeUrl
    url_for_client: str

    @property
    def port(self) -> int:
        return self.url.port


@contextlib.contextmanager
def spawn_fake_autopilot(
    url: str = "udpin:127.0.0.1:0",
    *args: str,
    timeout_s: float = 60.0,
    ready_timeout_s: float = 30.0,
) -> Iterator[FakeProcess]:
    """Run the fake as a subprocess, wait for ``listening on``, and kill it on exit.

    ``args`` are extra CLI options (``"--flavour", "ardupilot"``). The process also ends by
    itself after ``timeout_s`` seconds.
    """
    cmd = [
        sys.executable,
        "-m",
        "mavmission",
        "fake-autopilot",
        url,
        "--timeout",
        str(timeout_s),
        *args,
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1
    )
    try:
        line = _read_line(proc, ready_timeout_s)
        match = _READY.search(line)
        if match is None:
            proc.kill()
            _, err = proc.communicate(timeout=5)
            raise RuntimeError(
                f"fake-autopilot did not start: {line.strip() or '(no output)'} {err.strip()}"
            )
        where = FakeUrl(match.group(1), match.group(2), int(match.group(3)))
        client = f"{_CLIENT_SCHEME[where.scheme]}:{where.host}:{where.port}"
        yield FakeProcess(proc, where, client)
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


def _read_line(proc: subprocess.Popen[str], timeout: float) -> str:
    """The first stdout line, or '' after ``timeout`` (no fixed sleep: select on the pipe)."""
    assert proc.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout):
            return ""
    return proc.stdout.readline()
