"""Real autopilots for end-to-end tests: ArduCopter and PX4 SITL, started and stopped here.

The binaries are named by environment variables (a user's clone has none, so tests skip
without them):

- ``MAVMISSION_ARDUPILOT_SITL``: the ``arducopter`` SITL binary (a ``copter.parm`` next to
  it is used as defaults), or a ``run_sitl.sh`` that takes ``SITL_WORKDIR``.
- ``MAVMISSION_PX4_SITL``: PX4's ``run_sitl.sh`` (``bin/px4`` and ``etc/`` beside it, the
  layout of ``make px4_sitl_sih`` output), run with ``PX4_WORKDIR``.

Each SITL runs with its working folder in a temporary directory, under ``timeout`` as a
backstop, and is stopped by its PID. Both listen on all interfaces: ``make sitl-test`` runs
the tests inside a private network namespace (``unshare -n``) where the machine allows it.

A PX4 tree whose ``bin/px4-*`` command aliases are plain files without the execute bit
(symlinks flattened when the tree was copied) cannot start: its rcS fails with
``px4-param: Permission denied``. :func:`runnable_px4` then builds a runnable copy in a
temporary folder: real symlinks to the same ``px4`` binary, the same ``etc``.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path

from mavmission.mavlink.faults import FaultLine, FaultSpec

ARDUPILOT_ENV = "MAVMISSION_ARDUPILOT_SITL"
PX4_ENV = "MAVMISSION_PX4_SITL"
#: Lossy runs per autopilot (``MAVMISSION_SITL_LOSSY_RUNS``; the issue asks for 50).
LOSSY_RUNS = int(os.environ.get("MAVMISSION_SITL_LOSSY_RUNS", "3"))
#: Backstop for one SITL process (seconds); tests stop it much earlier. A long lossy series
#: (about 30 s a run of 500 items) gets its share on top, so the backstop never cuts it.
SITL_MAX_S = 900 + 240 * LOSSY_RUNS
ARDUPILOT_URL = "tcp:127.0.0.1:5760"
ARDUPILOT_URL_SERIAL1 = "tcp:127.0.0.1:5762"
PX4_URL = "udpin:127.0.0.1:14550"
HOME = (47.397742, 8.545594, 488.0)


@dataclass
class Sitl:
    """One running SITL: its MAVLink URL, working folder and log."""

    url: str
    workdir: Path
    log: Path
    process: subprocess.Popen[bytes]

    def log_tail(self, lines: int = 30) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return "(no log)"


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        with suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            with suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def _wait_port(port: int, timeout_s: float, proc: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"SITL exited with {proc.returncode} before opening port {port}")
        with socket.socket() as s, suppress(OSError):
            s.settimeout(0.2)
            s.connect(("127.0.0.1", port))
            return
        time.sleep(0.1)
    raise RuntimeError(f"SITL did not open TCP port {port} within {timeout_s} s")


@contextmanager
def ardupilot_sitl(binary: str, *, wipe: bool = True) -> Iterator[Sitl]:
    """ArduCopter SITL on tcp:127.0.0.1:5760 (SERIAL0) and 5762 (SERIAL1).

    It boots only when the first client connects (waiting for TCP 5760 here does not
    count: SITL waits for a client it keeps). Home is :data:`HOME`.
    """
    path = Path(binary)
    with tempfile.TemporaryDirectory(prefix="mavmission-ap-") as tmp:
        work = Path(tmp)
        log = work / "sitl.log"
        env = dict(os.environ, SITL_WORKDIR=str(work))
        extra = ["-w"] if wipe else []
        if path.suffix == ".sh":
            cmd = [str(path), *extra]
        else:
            cmd = [str(path), "--model", "+", "--speedup", "1", "--sim-address=127.0.0.1"]
            defaults = path.parent / "copter.parm"
            if defaults.exists():
                cmd += ["--defaults", str(defaults)]
            cmd += ["-I0", "--home", ",".join(f"{v:g}" for v in HOME) + ",0", *extra]
        with log.open("wb") as out:
            proc = subprocess.Popen(
                ["timeout", str(SITL_MAX_S), *cmd],
                cwd=work,
                env=env,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        try:
            _wait_port(5760, 30.0, proc)
            yield Sitl(ARDUPILOT_URL, work, log, proc)
        finally:
            _stop(proc)


def runnable_px4(run_sitl: Path, into: Path) -> Path:
    """``run_sitl`` itself if its tree can start, else a runnable copy built in ``into``."""
    root = run_sitl.resolve().parent
    aliases = [p for p in (root / "bin").glob("px4-*") if p.name != "px4-alias.sh"]
    broken = [p for p in aliases if not p.is_symlink() and not os.access(p, os.X_OK)]
    if not broken:
        return run_sitl
    binary = root / "bin" / "px4"
    (into / "bin").mkdir(parents=True, exist_ok=True)
    (into / "bin" / "px4").symlink_to(binary)
    for alias in (root / "bin").iterdir():
        if alias.name == "px4":
            continue
        target = into / "bin" / alias.name
        if alias.stat().st_size <= 8 and alias.read_text(errors="replace").strip() == "px4":
            target.symlink_to("px4")  # what the build made: an alias of the one binary
        else:
            target.symlink_to(alias)
    (into / "etc").symlink_to(root / "etc")
    script = into / "run_sitl.sh"
    text = run_sitl.read_text()
    lines = [f"HERE={into}" if ln.startswith("HERE=") else ln for ln in text.splitlines()]
    script.write_text("\n".join(lines) + "\n")
    script.chmod(0o755)
    return script


@contextmanager
def px4_sitl(run_sitl: str) -> Iterator[Sitl]:
    """PX4 SITL (SIH) sending MAVLink to udp 127.0.0.1:14550, listening on 18570."""
    with tempfile.TemporaryDirectory(prefix="mavmission-px4-") as tmp:
        tmpdir = Path(tmp)
        script = runnable_px4(Path(run_sitl), tmpdir / "tree")
        work = tmpdir / "work"
        work.mkdir()
        log = tmpdir / "px4.log"
        env = dict(os.environ, PX4_WORKDIR=str(work))
        env.pop("PX4_INTERACTIVE", None)
        with log.open("wb") as out:
            proc = subprocess.Popen(
                ["timeout", str(SITL_MAX_S), "bash", str(script)],
                cwd=tmpdir,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        try:
            yield Sitl(PX4_URL, work, log, proc)
        finally:
            _stop(proc)


def binary(env: str) -> str | None:
    value = os.environ.get(env, "").strip()
    return value or None


def have_namespace_tools() -> bool:
    return shutil.which("unshare") is not None


# --------------------------------------------------------------------------- lossy relays


class TcpFrameRelay:
    """A lossy TCP relay on 127.0.0.1 for one ground station at a time, frame by frame.

    The stream is cut into MAVLink frames (v1 and v2, signed or not) and each frame goes
    through a fault line per direction (drop, duplicate, reorder), as a radio would lose
    whole packets. Stops by itself after ``timeout_s``.
    """

    def __init__(self, vehicle_port: int, spec: FaultSpec, *, timeout_s: float = 300.0) -> None:
        self.spec = spec
        self._vehicle_port = vehicle_port
        self._listen = socket.socket()
        self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listen.bind(("127.0.0.1", 0))
        self._listen.listen(1)
        self.port: int = self._listen.getsockname()[1]
        self._deadline = time.monotonic() + timeout_s
        self._stop = threading.Event()
        self._lines: dict[str, FaultLine[bytes]] = {
            "up": spec.line("up"),
            "down": spec.line("down"),
        }
        self._thread = threading.Thread(target=self._serve, name="tcp-relay", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        self._listen.settimeout(0.2)
        while not self._stop.is_set() and time.monotonic() < self._deadline:
            try:
                gcs, _ = self._listen.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            vehicle = socket.create_connection(("127.0.0.1", self._vehicle_port), 5.0)
            pumps = [
                threading.Thread(target=self._pump, args=(gcs, vehicle, "up"), daemon=True),
                threading.Thread(target=self._pump, args=(vehicle, gcs, "down"), daemon=True),
            ]
            for p in pumps:
                p.start()
            for p in pumps:
                p.join()
            for s in (gcs, vehicle):
                s.close()

    def _pump(self, src: socket.socket, dst: socket.socket, direction: str) -> None:
        line = self._lines[direction]
        src.settimeout(0.02)
        buf = b""
        try:
            while not self._stop.is_set() and time.monotonic() < self._deadline:
                now = time.monotonic()
                for frame in line.due(now):
                    dst.sendall(frame)
                try:
                    data = src.recv(65536)
                    if not data:
                        break
                    buf += data
                except TimeoutError:
                    pass
                frames, buf = split_frames(buf)
                now = time.monotonic()
                for frame in frames:
                    line.submit(frame, now)
        except OSError:
            pass
        finally:
            with suppress(OSError):
                dst.shutdown(socket.SHUT_RDWR)
            with suppress(OSError):
                src.shutdown(socket.SHUT_RDWR)

    @property
    def stats(self) -> dict[str, dict[str, int]]:
        return {k: dict(v.stats) for k, v in self._lines.items()}

    def stop(self) -> None:
        self._stop.set()
        with suppress(OSError):
            self._listen.close()
        self._thread.join(5.0)

    def __enter__(self) -> TcpFrameRelay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def split_frames(buf: bytes) -> tuple[list[bytes], bytes]:
    """Whole MAVLink frames at the start of ``buf`` and the rest (bytes before a magic
    byte are passed on as their own chunk, so nothing is invented or lost by the cutting)."""
    out: list[bytes] = []
    i = 0
    while i < len(buf):
        magic = buf[i]
        if magic not in (0xFD, 0xFE):
            j = i + 1
            while j < len(buf) and buf[j] not in (0xFD, 0xFE):
                j += 1
            out.append(buf[i:j])
            i = j
            continue
        if len(buf) - i < 3:
            break
        length = buf[i + 1]
        if magic == 0xFD:
            signed = buf[i + 2] & 0x01
            total = 12 + length + (13 if signed else 0)
        else:
            total = 8 + length
        if len(buf) - i < total:
            break
        out.append(buf[i : i + total])
        i += total
    return out, buf[i:]
