"""`hero bench view`: the viewer's scene-update rate while a reach runs, with a headless browser connected.

A headless Chromium (Debian's package, driven by Playwright) plays the user's browser. The reach runs three
times on the same robot and target: without a viewer (the baseline), with the viewer unpaced (the simulation
as fast as it goes, robot updates capped at ``max_rate_hz``) and paced to real time (one update per 50 Hz
control step). The rate is the median of 1 / interval between robot updates over each reach.
"""

from __future__ import annotations

import os
import platform
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Self

import numpy as np

from hero.errors import HeroError, InvalidInputError

# Debian's chromium headless with software WebGL (SwiftShader), no sandbox (containers, CI), nothing that
# reaches out to the network
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser")
VIEWPORT = (960, 600)  # as viser's own end-to-end suite on software WebGL
TARGET_HZ = 30.0  # the viewer's target: ≥ 30 scene updates per second while a reach runs


def find_chromium() -> str | None:
    """$HERO_CHROMIUM, else Debian's /usr/bin/chromium, else a chromium on the PATH; None when there is none."""
    env = os.environ.get("HERO_CHROMIUM")
    for candidate in ((env,) if env else ()) + CHROMIUM_CANDIDATES:
        path = candidate if os.path.isabs(candidate) else shutil.which(candidate)
        if path and os.access(path, os.X_OK):
            return path
    return None


def check_browser() -> None:
    """Raise InvalidInputError unless Playwright and a Chromium are installed."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError as exc:
        raise InvalidInputError(
            "the headless browser needs Playwright (pip install 'hero[test]'); or measure "
            "without a browser: --no-browser"
        ) from exc
    if find_chromium() is None:
        raise InvalidInputError(
            "no Chromium found: install Debian's chromium (scripts/system-deps.sh, or apt-get "
            "install chromium), set HERO_CHROMIUM to a Chromium binary, or pass --no-browser"
        )


class HeadlessClient:
    """A headless Chromium page on the viewer's URL; the constructor returns once the page is connected
    (viser's status no longer reads "Connecting...")."""

    def __init__(self, url: str, executable: str | None = None, timeout_s: float = 60.0):
        try:
            from playwright.sync_api import sync_playwright
        except ImportError as exc:
            raise HeroError("the headless browser needs Playwright: pip install 'hero[test]'") from exc
        executable = executable or find_chromium()
        if executable is None:
            raise HeroError(
                "no Chromium found: install Debian's chromium (apt-get install chromium) or set "
                "HERO_CHROMIUM to a Chromium binary"
            )
        self._cdp = None
        self._profile = tempfile.TemporaryDirectory(prefix="hero-chromium-")
        self._pw = sync_playwright().start()
        try:
            self._context = self._pw.chromium.launch_persistent_context(
                self._profile.name,
                executable_path=executable,
                args=list(CHROMIUM_FLAGS),
                headless=True,
                viewport={"width": VIEWPORT[0], "height": VIEWPORT[1]},
            )
            self.page = self._context.new_page()
            self.page.goto(url, timeout=timeout_s * 1e3)
            self.page.wait_for_function(
                "() => !document.body.innerText.includes('Connecting...')", timeout=timeout_s * 1e3
            )
        except Exception:
            self.close()
            raise

    def text(self) -> str:
        return self.page.inner_text("body")

    def screenshot(self, path: str | Path | None = None) -> np.ndarray:
        """The page as an RGB array (H×W×3 uint8), also saved as PNG at ``path``."""
        import base64
        import io

        from PIL import Image

        # DevTools' own capture: Playwright's first page.screenshot() waits ~10 s on software WebGL
        if self._cdp is None:
            self._cdp = self._context.new_cdp_session(self.page)
        png = base64.b64decode(self._cdp.send("Page.captureScreenshot", {"format": "png"})["data"])
        if path is not None:
            Path(path).write_bytes(png)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def settled_screenshot(
        self,
        path: str | Path | None = None,
        timeout_s: float = 60.0,
        period_s: float = 0.5,
        tolerance: float = 0.5,
        stable: int = 3,
    ) -> np.ndarray:
        """A screenshot once the page has stopped changing: ``stable`` captures in a row, ``period_s`` apart,
        each within ``tolerance`` (mean absolute difference, 0–255) of the one before. Software WebGL takes
        seconds to load the meshes and the lighting. Raises HeroError when the page still changes after
        ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        last, calm = self.screenshot().astype(np.int16), 0
        while time.monotonic() < deadline:
            self.wait(period_s)
            shot = self.screenshot(path)
            calm = calm + 1 if np.abs(shot.astype(np.int16) - last).mean() < tolerance else 0
            if calm >= stable:
                return shot
            last = shot.astype(np.int16)
        raise HeroError(f"the viewer page was still changing after {timeout_s:.0f} s")

    def wait(self, seconds: float) -> None:
        self.page.wait_for_timeout(seconds * 1e3)

    def close(self) -> None:
        try:
            if getattr(self, "_context", None) is not None:
                self._context.close()
        finally:
            self._pw.stop()
            self._profile.cleanup()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class ViewBenchConfig:
    seconds: float = 8.0  # simulated seconds per reach
    browser: bool = True  # connect a headless Chromium while the reaches run
    max_rate_hz: float = 60.0  # the viewer's cap on robot updates (ViewerConfig.max_rate_hz)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.seconds) and 1.0 <= self.seconds <= 120.0):
            raise InvalidInputError(f"bench seconds must lie in [1, 120], got {self.seconds}")
        if not (np.isfinite(self.max_rate_hz) and 1.0 <= self.max_rate_hz <= 1000.0):
            raise InvalidInputError(f"max rate must lie in [1, 1000] Hz, got {self.max_rate_hz}")


def _reach(seconds: float, kinematics, callback=None) -> tuple[float, int]:
    from hero.tasks.reach import ReachConfig, ReachEpisode

    episode = ReachEpisode(ReachConfig(seconds=seconds), kinematics)
    t0 = time.perf_counter()
    log = episode.run(frame_callback=callback(episode) if callback else None)
    return time.perf_counter() - t0, len(log.time)


def run_view_bench(cfg: ViewBenchConfig, out: str | Path, command: str = "") -> dict:
    """Run the three reaches, write results.json and report.md to ``out``, return the results."""
    from tqdm import tqdm

    from hero.bench.report import write_json
    from hero.deploy.viewer import LoopFollower, Viewer, ViewerConfig
    from hero.kinematics.fk import Kinematics

    if cfg.browser:
        check_browser()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kinematics = Kinematics()
    results: dict = {
        "command": command,
        "config": asdict(cfg),
        "target_hz": TARGET_HZ,
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "runs": {},
    }
    with tqdm(total=3, desc="bench view", unit="reach") as bar:
        wall, steps = _reach(cfg.seconds, kinematics)
        results["runs"]["no_viewer"] = {"wall_s": wall, "control_steps": steps, "steps_per_s": steps / wall}
        bar.update()
        with Viewer(ViewerConfig(port=0, max_rate_hz=cfg.max_rate_hz, lighting="simple")) as viewer:
            client = None
            if cfg.browser:
                client = HeadlessClient(viewer.url)
                if not viewer.wait_for_client(30.0):
                    client.close()
                    raise HeroError("the headless browser loaded the page but never connected to the viewer")
            results["browser"] = client is not None
            try:
                for name, speed in (("viewer_unpaced", 0.0), ("viewer_real_time", 1.0)):
                    since = viewer.update_count
                    wall, steps = _reach(
                        cfg.seconds, kinematics, lambda ep, s=speed: LoopFollower(viewer, ep.loop, speed=s)
                    )
                    rate = viewer.update_rate(since)
                    results["runs"][name] = {
                        "speed": speed,
                        "wall_s": wall,
                        "control_steps": steps,
                        "steps_per_s": steps / wall,
                        **rate,
                        "meets_target": bool(rate["median_hz"] >= TARGET_HZ),
                    }
                    bar.update()
                if client is not None:
                    client.screenshot(out / "viewer.png")
            finally:
                if client is not None:
                    client.close()
    write_json(out / "results.json", results)
    (out / "report.md").write_text(report_markdown(results))
    return results


def report_markdown(results: dict) -> str:
    runs = results["runs"]
    lines = [
        "# Viewer scene-update rate during a reach",
        "",
        (
            f"{results['config']['seconds']:.0f} s simulated reach, {results['machine']['cpus']} CPUs, headless browser "
            f"connected: {'yes' if results.get('browser') else 'no'}; target ≥ {results['target_hz']:.0f} Hz (median)."
        ),
        "",
        "| run | wall (s) | control steps / s | robot updates | median (Hz) | p10 (Hz) | mean (Hz) | ≥ target |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in runs.items():
        if "median_hz" in r:
            lines.append(
                f"| {name} | {r['wall_s']:.2f} | {r['steps_per_s']:.0f} | {r['updates']:.0f} | "
                f"{r['median_hz']:.1f} | {r['p10_hz']:.1f} | {r['mean_hz']:.1f} | "
                f"{'yes' if r['meets_target'] else 'no'} |"
            )
        else:
            lines.append(f"| {name} | {r['wall_s']:.2f} | {r['steps_per_s']:.0f} | – | – | – | – | – |")
    if results.get("command"):
        lines += ["", f"`{results['command']}`"]
    return "\n".join(lines) + "\n"
