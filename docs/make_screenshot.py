"""Make docs/view.png: a headless Rerun viewer shows a recording at a chosen step.

    python docs/make_screenshot.py RUN.rrd docs/view.png --step 45 [--size 1600x900]

Unlike ``rerun x.rrd --headless --screenshot-to`` (what the tests run), this moves the
time cursor to ``--step`` first and waits for the viewer's start-up notices to fade,
through ``rerun.experimental.ViewerClient``. Needs rerun-sdk and Vulkan on the CPU
(``apt-get install mesa-vulkan-drivers libvulkan1``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("png", type=Path)
    ap.add_argument("--step", type=int, default=0, help="time cursor (step timeline)")
    ap.add_argument("--size", default="1600x900", help="window size in points, WxH")
    ap.add_argument("--wait", type=float, default=9.0, help="seconds for notices to fade")
    args = ap.parse_args()

    from rerun.experimental import ViewerClient

    rerun_bin = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    port = free_port()
    viewer = subprocess.Popen(
        [rerun_bin, str(args.rrd.resolve()), "--headless", "--bind", "127.0.0.1",
         "--port", str(port), "--window-size", args.size, "--hide-welcome-screen"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)  # the `rerun` script starts the viewer binary as a child
    try:
        client = None
        for _ in range(100):
            try:
                client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                client.get_state()
                break
            except Exception:  # not listening yet
                time.sleep(0.2)
        if client is None:
            raise SystemExit("the headless viewer did not start")
        time.sleep(2.0)
        client.set_time("step", sequence=args.step, play_state="paused")
        time.sleep(args.wait)
        args.png.parent.mkdir(parents=True, exist_ok=True)
        client.save_screenshot(str(args.png.resolve()))
        print(f"wrote {args.png}")
    finally:
        os.killpg(viewer.pid, signal.SIGTERM)  # the script and the viewer it started
        viewer.wait(timeout=20)


if __name__ == "__main__":
    main()
