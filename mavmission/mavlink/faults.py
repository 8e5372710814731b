"""Seeded packet loss, duplication, reordering and delay, for the fake autopilot and a relay.

A :class:`FaultLine` is one direction of a bad link: packets go in with :meth:`submit` and
come out of :meth:`due` when their (possibly delayed) time has come. Every decision is drawn
from a ``random.Random`` seeded per direction, so the same seed and the same packet sequence
give the same losses. :class:`UdpRelay` puts two fault lines between a ground station and any
UDP vehicle (e.g. MAVSDK's ``mission_raw_server``, which has no fault injection of its own).
"""

from __future__ import annotations

import contextlib
import heapq
import random
import selectors
import socket
import threading
import time
from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["FaultLine", "FaultSpec", "UdpRelay"]

T = TypeVar("T")

#: A reordered packet is held back by a random extra delay in this range (seconds), so that
#: the packets after it overtake it.
REORDER_HOLD_S = (0.005, 0.05)


@dataclass(frozen=True)
class FaultSpec:
    """Probabilities per packet (0..1), a fixed delay in ms and the seed."""

    loss: float = 0.0
    dup: float = 0.0
    reorder: float = 0.0
    delay_ms: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("loss", "dup", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a probability in 0..1, got {value}")
        if self.delay_ms < 0:
            raise ValueError(f"delay_ms must be >= 0, got {self.delay_ms}")

    @property
    def clean(self) -> bool:
        return self.loss == self.dup == self.reorder == self.delay_ms == 0.0

    def line(self, direction: str) -> FaultLine[T]:
        """A fault line for one direction; ``direction`` keeps the two random streams apart."""
        return FaultLine(self, f"{self.seed}/{direction}")


class FaultLine(Generic[T]):
    """One direction of a lossy link: a seeded decision per packet and a release queue."""

    def __init__(self, spec: FaultSpec, seed: str) -> None:
        self.spec = spec
        self._rng = random.Random(seed)
        self._heap: list[tuple[float, int, T]] = []
        self._counter = 0
        self.stats = {"in": 0, "lost": 0, "duplicated": 0, "reordered": 0}

    def submit(self, packet: T, now: float) -> None:
        spec, rng = self.spec, self._rng
        self.stats["in"] += 1
        if spec.clean:
            self._push(now, packet)
            return
        if rng.random() < spec.loss:
            self.stats["lost"] += 1
            return
        copies = 1
        if rng.random() < spec.dup:
            copies = 2
            self.stats["duplicated"] += 1
        for _ in range(copies):
            at = now + spec.delay_ms / 1000.0
            if rng.random() < spec.reorder:
                self.stats["reordered"] += 1
                at += rng.uniform(*REORDER_HOLD_S)
            self._push(at, packet)

    def _push(self, at: float, packet: T) -> None:
        self._counter += 1
        heapq.heappush(self._heap, (at, self._counter, packet))

    def due(self, now: float) -> list[T]:
        """Packets whose time has come, in release order."""
        out = []
        while self._heap and self._heap[0][0] <= now:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def next_due(self) -> float | None:
        return self._heap[0][0] if self._heap else None


class UdpRelay:
    """A lossy UDP relay on 127.0.0.1: ground station <-> relay <-> vehicle.

    The ground station talks to ``relay.port``; the relay forwards to ``vehicle_port`` and
    sends the vehicle's replies back to whichever ground station address spoke last. Each
    datagram is one packet for the fault lines. Stops by itself after ``timeout_s``.
    """

    def __init__(
        self,
        vehicle_port: int,
        spec: FaultSpec,
        *,
        timeout_s: float = 120.0,
        vehicle_side_port: int = 0,
    ) -> None:
        """``vehicle_side_port``: where the relay takes the vehicle's datagrams (0: any free
        port). PX4 SITL sends to a fixed port (14550), so the relay must listen there."""
        self.spec = spec
        self._vehicle = ("127.0.0.1", vehicle_port)
        self._timeout_s = timeout_s
        self._gcs_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._gcs_side.bind(("127.0.0.1", 0))
        self._vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_side.bind(("127.0.0.1", vehicle_side_port))
        self.port: int = self._gcs_side.getsockname()[1]
        self._up: FaultLine[bytes] = spec.line("up")
        self._down: FaultLine[bytes] = spec.line("down")
        self._gcs_addr: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._wake_r, self._wake_w = socket.socketpair()
        self._thread = threading.Thread(target=self._run, name="udp-relay", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._gcs_side, selectors.EVENT_READ, "gcs")
        sel.register(self._vehicle_side, selectors.EVENT_READ, "vehicle")
        sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        deadline = time.monotonic() + self._timeout_s
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if now >= deadline:
                    break
                for data in self._up.due(now):
                    self._vehicle_side.sendto(data, self._vehicle)
                for data in self._down.due(now):
                    if self._gcs_addr is not None:
                        self._gcs_side.sendto(data, self._gcs_addr)
                wake = [t for t in (self._up.next_due(), self._down.next_due()) if t is not None]
                wait = min([deadline, *wake]) - now
                for key, _ in sel.select(max(0.0, wait)):
                    now = time.monotonic()
                    if key.data == "wake":
                        return
                    sock: socket.socket = key.fileobj  # type: ignore[assignment]
                    try:
                        data, addr = sock.recvfrom(65535)
                    except OSError:  # e.g. ICMP port unreachable from a gone peer
                        continue
                    if key.data == "gcs":
                        self._gcs_addr = addr
                        self._up.submit(data, now)
                    else:
                        self._down.submit(data, now)
        finally:
            sel.close()
            for s in (self._gcs_side, self._vehicle_side, self._wake_r):
                s.close()

    @property
    def stats(self) -> dict[str, dict[str, int]]:
        return {"up": dict(self._up.stats), "down": dict(self._down.stats)}

    def stop(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")
        self._thread.join(5.0)
        self._wake_w.close()

    def __enter__(self) -> UdpRelay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
