"""Screenshots of the experiment for the README: the video screen and the response screen.

Builds the experiment from the demo stimulus (``flatland experiment build docs/demo/stimulus.npz --practice 0
--per-subject 1``) into a temporary folder, serves it as a plain static site (the mode of a study hosted
elsewhere), walks through consent, instructions and quizzes in headless Chromium, and saves
``docs/experiment/video.png`` (the video half-way) and ``docs/experiment/response.png`` (the report, partly
answered). Needs Chromium (tools/ensure-chromium) and Playwright.

Usage:  .venv/bin/python tools/screenshot_experiment.py
"""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "experiment"
RIGHT = {"goals": "to get the ball to a coloured corner", "relationship": "adversarial: it hinders the other",
         "strength": "pushes things harder, so it moves the ball or the other agent more easily"}


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


def kind(page) -> str:
    return page.evaluate("() => (window.flatlandJsPsych.getCurrentTrial() || {data: {}}).data.kind || ''")


def main() -> None:
    from playwright.sync_api import sync_playwright

    chromium = os.environ.get("FLATLAND_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not chromium:
        raise SystemExit("no Chromium: run tools/ensure-chromium or set FLATLAND_CHROMIUM")
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        site = Path(tmp) / "site"
        subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "experiment", "build",
                        str(ROOT / "docs" / "demo" / "stimulus.npz"), "--practice", "0", "--per-subject", "1",
                        "--out", str(site), "-q"], check=True)
        handler = functools.partial(QuietHandler, directory=str(site))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True,
                                        args=["--autoplay-policy=no-user-gesture-required"])
            page = browser.new_page(viewport={"width": 1000, "height": 760}, device_scale_factor=1)
            page.goto(f"http://127.0.0.1:{server.server_port}/?subject=readme")
            for _ in range(400):
                now = kind(page)
                if now in ("consent", "message"):
                    page.click(".jspsych-btn >> nth=0")
                elif now == "instructions":
                    while page.is_visible("#jspsych-instructions-next"):
                        page.click("#jspsych-instructions-next")
                elif now == "quiz":
                    quiz = page.evaluate("() => window.flatlandJsPsych.getCurrentTrial().data.quiz")
                    page.check(f"input[type=radio][value='{RIGHT[quiz]}']")
                    page.click("#jspsych-survey-multi-choice-next")
                elif now == "test_video":
                    page.wait_for_function("() => document.querySelector('video') && "
                                           "document.querySelector('video').currentTime > 4.5", timeout=30000)
                    page.evaluate("() => document.querySelector('video').pause()")
                    page.screenshot(path=str(OUT / "video.png"))
                    page.evaluate("() => { const v = document.querySelector('video'); v.currentTime = v.duration;"
                                  " v.play(); }")
                    page.wait_for_selector(".jspsych-btn:not([disabled])", timeout=30000)
                    page.click(".jspsych-btn")
                elif now == "response":
                    page.wait_for_selector(".fl-form")
                    for name in ("goal_0_5", "goal_1_11", "goal_1_0"):
                        page.check(f"input[name={name}]")
                    page.check("input[name=relationship][value=adversarial]")
                    page.set_viewport_size({"width": 1000, "height": 980})
                    page.screenshot(path=str(OUT / "response.png"))
                    break
                page.wait_for_timeout(50)
            else:
                raise SystemExit(f"did not reach the response screen (last: {kind(page)!r})")
            browser.close()
        server.shutdown()
    print(f"wrote {OUT / 'video.png'} and {OUT / 'response.png'}")


if __name__ == "__main__":
    main()
