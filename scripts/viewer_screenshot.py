"""Screenshot of the rerun viewer showing a play.py recording (how docs/img/viewer.png is made).

Runs the rerun 0.41 viewer headless (offscreen; on a machine without a GPU Vulkan's lavapipe
works: ``WGPU_BACKEND=vulkan``), loads the recording, applies the play blueprint, pauses at
``time_s`` and saves a PNG:

    WGPU_BACKEND=vulkan python scripts/viewer_screenshot.py play.rrd out.png 2.5
    convert out.png -resize 1200x docs/img/viewer.png
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import rerun_cli
from rerun.experimental import ViewerClient

from hybridmimic_rl.viz.blueprint import play_blueprint

PORT = 9877
URL = f"rerun+http://127.0.0.1:{PORT}/proxy"


def wait_for(fn, what: str, tries: int):
    for _ in range(tries):
        try:
            out = fn()
            if out:
                return out
        except Exception:  # the viewer is still starting: connection refused etc.
            pass
        time.sleep(1)
    raise RuntimeError(f"viewer_screenshot: {what} timed out")


def main(rrd: str, png: str, t_s: float) -> None:
    if not Path(rrd).is_file():
        raise FileNotFoundError(f"viewer_screenshot: no recording at {rrd}")
    exe = Path(rerun_cli.__file__).parent / "rerun"
    viewer = subprocess.Popen([str(exe), "--headless", "--port", str(PORT), "--window-size", "1600x900"])
    try:
        v = wait_for(lambda: (c := ViewerClient.connect(URL)) and c.get_state() and c, "viewer start", 60)
        v.open([rrd])

        def loaded():
            st = v.get_state()
            return st if not st.loading and st.recordings and st.recordings[0].timelines else None

        rec = wait_for(loaded, f"loading {rrd}", 120).recordings[0]
        v.set_location(rec.location)
        # the viewer gives a file it opens itself a generated application id: key the blueprint to it
        play_blueprint().connect_grpc(application_id=rec.store_id.split(":")[1], url=URL)
        time.sleep(3)
        v.set_time("time", duration=t_s, play_state="paused", recording=rec.store_id)
        time.sleep(5)
        v.save_screenshot(png)
        print(f"saved {png}")
    finally:
        viewer.terminate()
        viewer.wait(10)


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]) if len(sys.argv) == 4 else 2.5)
