"""Make docs/report.png: the top of the HTML report of a log, as headless Chromium draws it.

    python docs/make_report_png.py [LOG] [PNG] [--size 1000x1500]

Defaults: sample_logs/mountaincar/eval.mcap and docs/report.png. The page is written by
``hacaudit report LOG --format html`` into a temporary folder; Chromium (``chromium``,
``chromium-browser`` or ``google-chrome`` on PATH, or $CHROMIUM) takes the screenshot.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def chromium() -> str:
    for name in (os.environ.get("CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        if name and shutil.which(name):
            return shutil.which(name)
    sys.exit("error: no Chromium on PATH (set $CHROMIUM to its path)")


def screenshot(log: Path, png: Path, size: str = "1000,1500") -> None:
    """The HTML report of ``log``, screenshot into ``png`` at ``size`` (``W,H`` pixels)."""
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "report.html"
        log = log.resolve()
        shown = log.relative_to(ROOT) if log.is_relative_to(ROOT) else log  # the title says this path
        subprocess.run([sys.executable, "-c", "from hacaudit_cli.main import run; run()", "report", str(shown),
                        "--format", "html", "--out", str(page)], check=True, cwd=ROOT)
        png.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        f"--screenshot={png.resolve()}", f"--window-size={size}", page.as_uri()],
                       check=True, capture_output=True, timeout=120)
    print(f"wrote {png}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path, nargs="?", default=ROOT / "sample_logs" / "mountaincar" / "eval.mcap")
    ap.add_argument("png", type=Path, nargs="?", default=ROOT / "docs" / "report.png")
    ap.add_argument("--size", default="1000x1500", help="window size in pixels, WxH")
    args = ap.parse_args()
    screenshot(args.log, args.png, args.size.replace("x", ","))


if __name__ == "__main__":
    main()
