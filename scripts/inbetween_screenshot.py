"""A screenshot of the real window after in-betweening keyframes with candidates (docs/screenshots/).

    xvfb-run -a -s "-screen 0 1280x720x24" python scripts/inbetween_screenshot.py --out docs/screenshots \
        --tag 1280x720

Launches the editor on the bundled model and the demo song, generates an 8-second dance, pins its pose every
second from the first frame to the last (the keys of an in-between), resamples with three candidates and grabs
the screen with the second candidate shown: the first is the in-betweener's most likely in-between, the others
the diffusion's texture around it ("Keys' texture" in the Pins group).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> int:
    from shot_window import open_window, screenshot_parser
    from shot_window import wait as wait_for
    args = screenshot_parser(__doc__).parse_args()
    from core.paths import demo_song
    app, w, _, out, tag = open_window(args, "mofusion_shots_", audio=demo_song())
    screen = app.primaryScreen()
    md = w.model

    def wait(cond, timeout=900.0):
        wait_for(app, cond, timeout)

    wait(lambda: md.audio is not None and md.checkpoint is not None)
    md.update_settings(length_s=8.0)
    applied = []
    w.generation_applied.connect(applied.append)
    w.generation.generate()
    wait(lambda: applied)
    n = md.n_frames
    for f in list(range(0, n, 30)) + [n - 1]:
        w.editing.pin_keyframe(f)
    md.update_settings(candidates=3)
    w.generation.resample()
    wait(lambda: len(applied) >= 2)
    w.display.seek(3.5)
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < 0.8:
        app.processEvents()
        time.sleep(0.005)
    path = out / f"inbetween_candidates_{tag}.png"
    screen.grabWindow(0).save(str(path))
    print("wrote", path, "-", md.status_text if hasattr(md, "status_text") else "")
    w.close()
    app.processEvents()
    return 0


if __name__ == "__main__":
    sys.exit(main())
