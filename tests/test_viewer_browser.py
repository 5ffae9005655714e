"""End to end in headless Chromium: cm-play --viewer on a checkpoint trained for two
iterations; the page shows the robot; clicking the pelvis toggle changes the server's
contact command and the page's label indicator.

Part of the suite (marker ``browser``: ``-m browser`` runs it alone); about three minutes
on two CPU cores, most of it training and loading. Chromium comes from the system packages
(installed with apt-get when missing, as root); the test is skipped, saying why, when it
can't be had.
``CM_VIEWER_SCREENSHOT=docs/images/viewer.png`` also keeps the screenshot there.
"""

from __future__ import annotations

import os
import queue
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from browser_cdp import Browser, install_chromium

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[1]
ROW = "document.querySelector('.cm-contact-table tr[data-body=pelvis]')"
PELVIS_BUTTON = ("Array.from(document.querySelectorAll('button'))"
                 ".find(b => b.innerText.startsWith('pelvis:'))")


def cli(module: str, *args: str, **kw: object) -> subprocess.Popen[str]:
    env = {**os.environ, "WARP_CACHE_PATH": str(REPO / ".warp_cache")}
    return subprocess.Popen([sys.executable, "-m", module, *args], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def robot_pixels(png: Path) -> int:
    """Pixels of the robot's light blue-grey in the 3D view (left of the panel, clear of
    the notification and the axes gizmo); the floor grid is neutral grey."""
    import imageio.v2 as imageio

    im = imageio.imread(png)[150:700, 100:850, :3].astype(int)
    r, g, b = im[..., 0], im[..., 1], im[..., 2]
    return int(((r > 90) & (r < 240) & (b - r >= 4) & (abs(r - g) <= 3)).sum())


@pytest.fixture(scope="module")
def chromium() -> str:
    binary = install_chromium()
    if binary is None:
        pytest.skip("chromium is not installed and `apt-get install chromium` failed or "
                    "is not available here")
    return binary


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log_dir = tmp_path_factory.mktemp("viewer_run")
    proc = cli("contactmimic.cli.train", "--task", "Sit-And-Squat", "--num-envs", "2",
               "--max-iterations", "2", "--device", "cpu", "--log-dir", str(log_dir))
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out[-2000:]
    (run_dir,) = (log_dir / "sit_and_squat").iterdir()
    return run_dir / "model_1.pt"


def test_viewer_toggle_in_the_browser(chromium: str, checkpoint: Path, tmp_path: Path) -> None:
    port = free_port()
    server = cli("contactmimic.cli.play", "--viewer", "--port", str(port), "--device", "cpu",
                 "--checkpoint", str(checkpoint))
    lines: queue.Queue[str] = queue.Queue()
    browser = None
    try:
        assert server.stdout is not None
        first = server.stdout.readline()
        assert first.strip() == f"viewer: http://127.0.0.1:{port} (Ctrl-C stops it)", first
        threading.Thread(target=lambda: [lines.put(x) for x in server.stdout], daemon=True
                         ).start()

        taken = cli("contactmimic.cli.play", "--viewer", "--port", str(port),
                    "--checkpoint", str(checkpoint))
        out, _ = taken.communicate(timeout=120)
        assert taken.returncode == 2
        assert out.strip().splitlines() == [
            f"error: port {port} on 127.0.0.1 is already in use (another viewer?); pass "
            "--port with a free port"]

        browser = Browser(chromium, tmp_path / "profile", width=1280, height=760)
        browser.goto(f"http://127.0.0.1:{port}/")
        browser.wait_for(f"{ROW} !== null && {PELVIS_BUTTON} !== undefined", timeout=120)
        assert browser.js(f"{ROW}.dataset.command") == "free"  # standing: no contact yet
        browser.js("document.querySelectorAll('.mantine-Notification-closeButton')"
                   ".forEach(b => b.click())")  # "software WebGL" notice
        time.sleep(3.0)  # a few frames of the scene
        shot = browser.screenshot(tmp_path / "viewer.png")
        assert robot_pixels(shot) > 1500, robot_pixels(shot)

        clicked_at = time.time()
        browser.js(f"{PELVIS_BUTTON}.click()")
        line = lines.get(timeout=60)
        # Sit-And-Squat's task bodies: the pelvis (now on) and both thighs (following the
        # clip, which labels no contact at frame 0)
        assert line.strip() == (
            "contact command: pelvis=1 left_hip_roll_link=0 right_hip_roll_link=0 "
            "(pelvis=on, left_hip_roll_link=clip, right_hip_roll_link=clip)"), line
        browser.wait_for(f"{ROW}.dataset.command === 'touch' && "
                         f"{PELVIS_BUTTON}.innerText === 'pelvis: on'", timeout=60)
        print(f"toggle to page indicator: {time.time() - clicked_at:.1f} s")
        time.sleep(2.0)  # the plot shows the command step
        after = browser.screenshot(tmp_path / "viewer_on.png")
        assert after.stat().st_size < 300_000
        keep = os.environ.get("CM_VIEWER_SCREENSHOT")
        if keep:
            shutil.copy(after, REPO / keep)
        assert server.poll() is None  # the server survives the page going away, below
        browser.close()
        browser = None
        time.sleep(1.0)
        assert server.poll() is None
    finally:
        if browser is not None:
            browser.close()
        server.terminate()
        server.wait(timeout=30)
