"""Open a recording in the rerun viewer that rerun-sdk ships: natively where there is a display,
or its web viewer served on localhost (``rerun --serve-web``), printing the page to open.

An MCAP recording is converted to a temporary ``.rrd`` first (:func:`write_rrd`); an ``.rrd``
opens as it is.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from urllib.parse import quote

from mvlab.inspect.rerun import write_rrd

WEB_VIEWER_PORT = 9090
GRPC_PORT = 9876
START_TIMEOUT_S = 30.0


def web_viewer_url(web_port: int, grpc_port: int) -> str:
    """The page of rerun's web viewer that streams the recording the gRPC proxy serves."""
    return f"http://127.0.0.1:{web_port}/?url=" + quote(
        f"rerun+http://localhost:{grpc_port}/proxy", safe="")


def has_display() -> bool:
    """Whether a native window can open (an X11 or Wayland display on Linux)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, process: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise OSError(f"the rerun web viewer exited with status {process.returncode} "
                          f"before serving port {port}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise OSError(f"the rerun web viewer did not serve port {port} within {timeout_s:.0f} s")


def _rrd_of(file: Path, workdir: Path, **conversion) -> Path:
    if not file.is_file():
        raise ValueError(f"no recording at {file}")
    if file.suffix == ".rrd":
        return file
    return write_rrd(file, workdir / f"{file.stem}.rrd", **conversion)


def view(file: str | Path, *, web: bool = False, web_port: int = WEB_VIEWER_PORT,
         grpc_port: int = GRPC_PORT, announce: Callable[[str], None] = print,
         **conversion) -> int:
    """Show ``file`` (MCAP or ``.rrd``) until the viewer exits; returns its exit status.

    ``web``: serve the web viewer on ``web_port`` (0: a free port) with its gRPC proxy on
    ``grpc_port`` (0: a free port) and ``announce`` the URL. ``conversion``: options of
    :func:`write_rrd` for an MCAP file.
    """
    if not web and not has_display():
        raise ValueError("no display for the native viewer (DISPLAY / WAYLAND_DISPLAY unset); "
                         "use --web to serve the web viewer on localhost")
    with tempfile.TemporaryDirectory(prefix="mvlab-view-") as workdir:
        rrd = _rrd_of(Path(file), Path(workdir), **conversion)
        command = [sys.executable, "-m", "rerun", str(rrd)]
        if not web:
            return subprocess.run(command, check=False).returncode
        web_port, grpc_port = web_port or free_port(), grpc_port or free_port()
        command += ["--serve-web", "--web-viewer-port", str(web_port), "--port", str(grpc_port)]
        # its own process group: `python -m rerun` starts the viewer binary as a child, and
        # both must end with this command (SIGTERM included), not linger serving the port
        process = subprocess.Popen(command, start_new_session=True)
        previous = signal.signal(signal.SIGTERM, _exit_on_sigterm)
        try:
            _wait_for_port(web_port, process, START_TIMEOUT_S)
            announce(f"rerun web viewer for {file}: open {web_viewer_url(web_port, grpc_port)}")
            return process.wait()
        except KeyboardInterrupt:
            return 0
        finally:
            signal.signal(signal.SIGTERM, previous)
            _stop_group(process)


def _exit_on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def _stop_group(process: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """SIGTERM the viewer's process group, SIGKILL what is left of it after ``timeout_s``."""
    try:
        os.killpg(process.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        process.poll()
        try:
            os.killpg(process.pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    process.wait()

