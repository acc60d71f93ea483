"""The README's screenshot of the results viewer: ``flatland view`` on the demo run, seeked to 5 s, in Chromium.

    .venv/bin/python tools/screenshot_viewer.py            # writes docs/demo/gspi/view.html and docs/viewer.png

Needs Playwright for Python (the ``test`` extra) and a Chromium: ``--chromium`` (default ``/usr/bin/chromium``,
Debian's), or Playwright's own when that path does not exist.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def seek_and_wait(page, seconds: float) -> None:
    """Seek the page's video and wait until the frame at ``seconds`` is shown (and the cursor moved)."""
    page.wait_for_function("document.getElementById('video').readyState >= 2", timeout=20000)
    page.evaluate("""(t) => new Promise((done) => {
        const v = document.getElementById('video');
        v.addEventListener('seeked', () => requestAnimationFrame(() => requestAnimationFrame(done)), {once: true});
        v.currentTime = t;
    })""", seconds)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, default=Path("docs/demo/gspi"), help="result folder (relative to the repo)")
    ap.add_argument("--stimulus", type=Path, default=Path("docs/demo/stimulus.npz"))
    ap.add_argument("--page", type=Path, default=None, help="the page to write (default: RUN/view.html)")
    ap.add_argument("--png", type=Path, default=Path("docs/viewer.png"))
    ap.add_argument("--at", type=float, default=5.0, help="seconds into the video")
    ap.add_argument("--chromium", type=Path, default=Path("/usr/bin/chromium"))
    args = ap.parse_args(argv)
    page_path = args.page or args.run / "view.html"
    subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "view", str(args.run), "--stimulus", str(args.stimulus),
                    "--out", str(page_path), "--quiet"], cwd=ROOT, check=True)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        exe = str(args.chromium) if args.chromium.is_file() else None
        browser = p.chromium.launch(executable_path=exe, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1160, "height": 900}, device_scale_factor=1)
            page.goto((ROOT / page_path).resolve().as_uri())
            seek_and_wait(page, args.at)
            page.mouse.move(0, 0)
            png = ROOT / args.png
            png.parent.mkdir(parents=True, exist_ok=True)
            tmp = png.with_name(f".{png.name}.tmp.png")
            page.screenshot(path=str(tmp), full_page=True)
            tmp.replace(png)
        finally:
            browser.close()
    print(f"wrote {page_path} and {args.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
