"""`mvlab-rec view --web` serves rerun's web viewer; headless Chromium shows the recording.

Needs Debian's ``chromium`` (``.ci/run`` installs it) and PyPI ``playwright`` (the dev extra,
driving the system browser: no browser download). The screenshot is kept as a test artifact in
``recordings/test-artifacts/web_viewer.png``.
"""

import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mvlab.record import Recorder

REPO = Path(__file__).resolve().parents[1]
ARTIFACT = REPO / "recordings" / "test-artifacts" / "web_viewer.png"
MAGENTA = (255, 0, 255)
# software WebGL in a headless container (the flags DESIGN.md lists as checked here)
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
LOAD_TIMEOUT_S = 90


def magenta_session(path: Path) -> None:
    """A recording whose camera image is one magenta field: easy to find in a screenshot."""
    K = np.array([[40.0, 0.0, 32.0], [0.0, 40.0, 24.0], [0.0, 0.0, 1.0]])
    with Recorder(path, task="scene_capture", seed=0, config_yaml="task: scene_capture\n") as rec:
        rec.log_calibration(K, 64, 48, 0)
        rec.log_transform("world", "camera", np.eye(4), 0)
        rec.log_rgb(np.full((48, 64, 3), MAGENTA, dtype=np.uint8), 0)
        rec.log_depth(np.full((48, 64), 0.8, dtype=np.float32), 0)


def magenta_share(png: bytes) -> float:
    import io

    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    close = np.abs(pixels - np.array(MAGENTA)).sum(axis=-1) < 60
    return float(close.mean())


def test_web_viewer_draws_the_recording(tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Debian's chromium is not installed (apt-get install -y chromium)")
    playwright = pytest.importorskip("playwright.sync_api", reason="PyPI playwright (dev extra)")
    path = tmp_path / "scene.mcap"
    magenta_session(path)
    viewer = subprocess.Popen(
        [sys.executable, "-m", "mvlab.inspect.cli", "view", str(path), "--web", "--web-port", "0",
         "--grpc-port", "0"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = viewer.stdout.readline()
        assert "open http://127.0.0.1:" in line, f"no URL printed: {line!r}"
        url = line.split("open ", 1)[1].strip()
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url)
            deadline, share, shot = time.monotonic() + LOAD_TIMEOUT_S, 0.0, b""
            while time.monotonic() < deadline and share < 0.01:
                time.sleep(3)
                shot = page.screenshot()
                share = magenta_share(shot)
            browser.close()
        ARTIFACT.parent.mkdir(parents=True, exist_ok=True)
        ARTIFACT.write_bytes(shot)
        assert share >= 0.01, (f"the viewer did not draw the camera image within "
                               f"{LOAD_TIMEOUT_S} s (magenta share {share:.4f}); see {ARTIFACT}")
    finally:
        viewer.terminate()
        viewer.wait(timeout=20)
    port = int(url.split("http://127.0.0.1:", 1)[1].split("/", 1)[0])
    assert _port_closed(port, timeout_s=5.0), f"the web viewer still serves port {port}"


def _port_closed(port: int, timeout_s: float) -> bool:
    """Whether nothing accepts connections on 127.0.0.1:port within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as probe:
            if probe.connect_ex(("127.0.0.1", port)) != 0:
                return True
        time.sleep(0.2)
    return False
