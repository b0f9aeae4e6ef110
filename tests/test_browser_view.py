"""`mag view` as a person sees it (issue 23): the page in headless Chromium, checked from its pixels.

The test starts `mag view` on a free port, drives Debian's Chromium through the DevTools protocol (a websocket;
no browser download), waits for the panel's "scene loaded" line (sent after every part), pauses the animation,
waits until two screenshots in a row agree (viser fades new meshes in), takes one at 1280 x 800, hides the arm
with the panel's "show arm" switch and takes the same view again. Masked: viser's software-rendering notice and
the side panel (their boxes read from the page). The arm must cover at least 3 % of what is left, the amber
object must be there, the page must not be blank. The static `--out` PNG gets the same check.
"""

from __future__ import annotations

import base64
import io
import json
import os
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA, ROOT
from PIL import Image

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium: .ci/run installs Debian's chromium package "
                                "(apt-get install -y chromium); none could be installed here")
websockets = pytest.importorskip("websockets.sync.client", reason="viser's websockets (mag[view]) not installed")
SHOTS = Path(os.environ.get("MAG_SHOTS", tempfile.gettempdir())) / "mag_browser_shots"
WIDTH, HEIGHT = 1280, 800
ARM_COVER = 0.03
"""Least fraction of the unmasked viewport the arm covers (issue 23)."""
OBJECT = np.array([245, 180, 20])
"""mag.views.meshes.OBJECT_COLOUR, restated: the held object's amber."""


PREVIEW = 4
"""Downscale of the screenshots compared while waiting for the page to settle."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Page:
    """One headless Chromium tab driven by the DevTools protocol."""

    def __init__(self) -> None:
        self.profile = tempfile.mkdtemp(prefix="mag-chromium-")
        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless=new", "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
             "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
             "--disable-quic", f"--user-data-dir={self.profile}", "--remote-debugging-port=0",
             f"--window-size={WIDTH},{HEIGHT}", "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        active = Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + 20
        while not (active.is_file() and active.read_text().strip()):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                raise RuntimeError("Chromium did not open its DevTools port")
            time.sleep(0.05)
        port = int(active.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            target = next(t for t in json.load(r) if t["type"] == "page")
        self.ws = websockets.connect(target["webSocketDebuggerUrl"], max_size=None, open_timeout=10)
        self.n = 0
        self.call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT, deviceScaleFactor=1, mobile=False)

    def call(self, method: str, **params):
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=30))
            if msg.get("id") == self.n:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg["result"]

    def js(self, expression: str):
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def wait_for_text(self, text: str, timeout: float) -> tuple[float, str]:
        """Poll the page until its text holds ``text``: the seconds it took and the page's text then."""
        t0 = time.monotonic()
        while text not in (page := self.js("document.body ? document.body.innerText : ''") or ""):
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"{text!r} not on the page after {timeout} s")
            time.sleep(0.2)
        return time.monotonic() - t0, page

    def shot(self, scale: int = 1) -> np.ndarray:
        """The viewport as (HEIGHT / scale, WIDTH / scale, 3) RGB."""
        clip = {"x": 0, "y": 0, "width": WIDTH, "height": HEIGHT, "scale": 1 / scale}
        data = self.call("Page.captureScreenshot", format="png", clip=clip)["data"]
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB")).astype(np.int16)

    def steady_shot(self, mask: np.ndarray, timeout: float = 15.0) -> np.ndarray:
        """A full-size screenshot once two quarter-size ones in a row agree (mean difference under 0.3 of 255
        where unmasked; the small ones are cheap to encode in software rendering)."""
        small = mask[::PREVIEW, ::PREVIEW]
        last, t0 = self.shot(PREVIEW), time.monotonic()
        while time.monotonic() - t0 < timeout:
            time.sleep(0.3)
            now = self.shot(PREVIEW)
            if now.shape[:2] == small.shape and np.abs(now - last)[small].mean() < 0.3:
                return self.shot()
            last = now
        raise AssertionError(f"the page kept changing for {timeout} s")

    def click_label(self, label: str) -> None:
        """Click the input of the panel's control labelled ``label``."""
        ok = self.js(f"(() => {{ const l = [...document.querySelectorAll('label')].find(l => l.textContent.trim() "
                     f"=== {json.dumps(label)}); if (!l) return false; document.getElementById(l.htmlFor).click(); "
                     f"return true; }})()")
        assert ok, f"no control {label!r} on the page"

    def boxes_of(self, texts: list[str]) -> list[list[float] | None]:
        """Per text, the page box (x, y, w, h) of the widest element under 440 px around the element that shows
        it (None: no such element); in one evaluation (each waits for a software-rendered frame, ~0.5 s)."""
        return self.js(f"""{json.dumps(texts)}.map(text => {{
            const leaf = [...document.querySelectorAll('body *')].find(e => !['SCRIPT', 'STYLE'].includes(e.tagName)
                && e.children.length === 0 && e.textContent.includes(text));
            if (!leaf) return null;
            let e = leaf;
            while (e.parentElement && e.parentElement.getBoundingClientRect().width < 440) e = e.parentElement;
            const r = e.getBoundingClientRect(); return [r.x, r.y, r.width, r.height]; }})""")

    def close(self) -> None:
        try:
            self.ws.close()
        finally:
            self.proc.terminate()
            self.proc.wait(timeout=10)
            shutil.rmtree(self.profile, ignore_errors=True)


def _mask(page: Page) -> np.ndarray:
    """True where the scene shows: everything but the software-rendering notice and the side panel (with a
    12 px margin; the panel from its title bar down)."""
    keep = np.ones((HEIGHT, WIDTH), dtype=bool)
    texts = ["Software WebGL", "scene loaded"]
    for text, box in zip(texts, page.boxes_of(texts), strict=True):
        if box is None:
            continue
        x, y, w, h = box
        top = 0 if text == "scene loaded" else y  # the panel's title bar sits above its scroll area
        keep[max(0, int(top) - 12):int(y + h) + 12, max(0, int(x) - 12):int(x + w) + 12] = False
    return keep


def _measure(with_arm: np.ndarray, without: np.ndarray, keep: np.ndarray) -> dict[str, float]:
    """Fractions of the unmasked viewport: where the arm changes the picture, the object's amber, and the
    spread of the picture (a blank page has none)."""
    changed = (np.abs(with_arm - without).max(axis=2) > 24) & keep
    rgb = with_arm[keep].astype(float)
    amber = np.linalg.norm(rgb / np.maximum(rgb.max(axis=1, keepdims=True), 1) - OBJECT / OBJECT.max(), axis=1)
    bright = rgb.max(axis=1) > 60
    return {"arm": float(changed.sum() / keep.sum()), "object": float(((amber < 0.18) & bright).mean()),
            "spread": float(rgb.std(axis=0).mean())}


@pytest.fixture(scope="module")
def few_grasps(tmp_path_factory) -> Path:
    """Four of the box's surface candidates (among them the UR5's and the Panda's best), as a CSV: the view
    needs one pair, not the whole sweep (a few seconds, not twenty)."""
    import pinocchio as pin

    import mag
    from mag.inputs.candidates import surface_candidates

    rows = ["rx,ry,rz,qx,qy,qz,qw"]
    for c in [surface_candidates(mag.load_object(ROOT / "objects" / "box.yaml"))[i] for i in (5, 6, 7, 8)]:
        q = pin.Quaternion(np.asarray(c.R_g))
        rows.append(",".join(f"{v:.9g}" for v in [*c.r_p, q.x, q.y, q.z, q.w]))
    path = tmp_path_factory.mktemp("grasps") / "few.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


DOC_VIEWS = {
    "ur5": "mag view --robot ur5 --object objects/box.yaml --task tasks/spatial_line.yaml --id 7 --branch RUN",
    "panda": "mag view --robot panda --object objects/box.yaml --task tasks/spatial_line.yaml",
}
"""docs/cli.md's served views, run here as written (tests/test_doc_snippets.py leaves them to this test)."""


def _start_view(robot: str, port: int, grasps: Path) -> tuple[subprocess.Popen, str]:
    if robot in DOC_VIEWS:
        args = shlex.split(DOC_VIEWS[robot])[1:]
    else:
        args = ["view", "--robot", robot, "--object", "box", "--task", str(ROOT / "tasks" / "spatial_line.yaml"),
                "--candidates", str(grasps)]
    proc = subprocess.Popen([sys.executable, "-m", "mag.cli", *args, "--port", str(port), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    lines = []
    assert proc.stdout is not None
    for line in proc.stdout:
        lines.append(line)
        if line.startswith("viewer at "):
            return proc, "".join(lines)
    raise AssertionError("mag view stopped before serving:\n" + "".join(lines))


@pytest.mark.parametrize("robot", ["ur5", "panda", str(DATA / "primitives.urdf")], ids=["ur5", "panda", "primitives"])
def test_browser_shows_the_arm_holding_the_object(robot, few_grasps):
    """In headless Chromium the panel shows the pair and its MAG, the slider and play; the arm covers >= 3 % of
    the viewport (against the same view with the arm hidden), the amber object shows, the page is not blank."""
    t0 = time.monotonic()
    port = _free_port()
    view, said = _start_view(robot, port, few_grasps)
    served = time.monotonic() - t0
    page = Page()
    try:
        page.call("Page.navigate", url=f"http://127.0.0.1:{port}/")
        loaded, text = page.wait_for_text("scene loaded", timeout=20)
        assert "MAG 0." in text and "t [s]" in text and "play" in text, text
        assert said.splitlines()[-2] in text  # the title mag view printed
        page.click_label("play")  # pause: the same instant with and without the arm
        keep = _mask(page)
        with_arm = page.steady_shot(keep)
        page.click_label("show arm")
        without = page.steady_shot(keep)
    finally:
        page.close()
        view.terminate()
        view.wait(timeout=10)
    name = Path(robot).stem
    SHOTS.mkdir(parents=True, exist_ok=True)
    Image.fromarray(with_arm.astype(np.uint8)).save(SHOTS / f"{name}.png")
    Image.fromarray(without.astype(np.uint8)).save(SHOTS / f"{name}_no_arm.png")
    got = _measure(with_arm, without, keep)
    print(name, {k: round(v, 4) for k, v in got.items()}, f"served after {served:.1f} s, loaded in {loaded:.1f} s, "
          f"{time.monotonic() - t0:.1f} s in all")
    assert got["arm"] >= ARM_COVER, got
    assert got["object"] > 0.002, got
    assert got["spread"] > 8, got
    # The time per arm is printed above, not asserted: speed is a benchmark's figure, not a test's verdict.


def test_static_png_shows_the_arm_and_the_object(tmp_path, few_grasps):
    """`mag view --out v.png` (the UR5): the same pixel check, against the same figure drawn without the arm."""
    import mag
    from mag.inputs.candidates import read_candidates_csv
    from mag.inputs.robot import load_robot_by_name_or_path
    from mag.views.viewer import grasp_scene, write_static

    out = tmp_path / "v.png"
    result = subprocess.run([sys.executable, "-m", "mag.cli", "view", "--robot", "ur5", "--object", "box", "--task",
                             str(ROOT / "tasks" / "spatial_line.yaml"), "--candidates", str(few_grasps),
                             "--out", str(out), "--quiet"],
                            capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    robot, box = load_robot_by_name_or_path("ur5"), mag.load_object(ROOT / "objects" / "box.yaml")
    task = mag.load_task(ROOT / "tasks" / "spatial_line.yaml")
    ev = mag.evaluate(robot, box, task, candidates=read_candidates_csv(few_grasps))
    scene = grasp_scene(robot, ev, ev.best_index(), box, geometry="collision", every=5, task=task)
    write_static(scene, tmp_path / "again.png")
    write_static(scene, tmp_path / "no_arm.png", hide=scene.robot_parts)
    with_arm = np.asarray(Image.open(out).convert("RGB")).astype(np.int16)
    again = np.asarray(Image.open(tmp_path / "again.png").convert("RGB")).astype(np.int16)
    without = np.asarray(Image.open(tmp_path / "no_arm.png").convert("RGB")).astype(np.int16)
    assert np.abs(with_arm - again).mean() < 1.0  # the CLI drew this scene
    keep = np.ones(with_arm.shape[:2], dtype=bool)
    keep[: with_arm.shape[0] // 8] = False  # the title
    got = _measure(with_arm, without, keep)
    assert got["arm"] >= ARM_COVER and got["object"] > 0.002 and got["spread"] > 8, got
