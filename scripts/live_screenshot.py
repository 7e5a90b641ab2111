"""A screenshot of the real window with a live session running (docs/screenshots/live_<tag>.png).

    xvfb-run -a -s "-screen 0 1280x720x24" python scripts/live_screenshot.py --out docs/screenshots --tag 1280x720

Launches the editor on the bundled model, opens File > Live input…, plays ``--song`` (default: the demo song) in
real time as the input (``file:``), grabs the screen (the X server's pixels, 3D view included) ``--after``
seconds into the session, then stops it and waits for the take to be kept.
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
    p = screenshot_parser(__doc__)
    p.add_argument("--song", default=None, help="the file played as the input (default: the bundled demo song)")
    p.add_argument("--after", type=float, default=6.0, help="seconds of live session before the grab")
    args = p.parse_args()
    from core.paths import demo_song
    app, w, tmp, out, tag = open_window(args, "mofusion_live_shot_")
    screen = app.primaryScreen()

    def wait(cond, timeout=300.0):
        wait_for(app, cond, timeout)

    wait(lambda: w.model.skeleton is not None and w.model.checkpoint_path)
    w.act_live.trigger()
    w.live.out_dir = tmp
    w.live_panel.add_file(args.song or demo_song())
    w.live_panel.start_button.click()
    wait(lambda: w.live.session is not None and w.live.drawn)
    t0 = time.perf_counter()
    wait(lambda: time.perf_counter() - t0 >= args.after)
    path = out / f"live_{tag}.png"
    screen.grabWindow(0).save(str(path))
    print("wrote", path, "-", w.live_panel.stats_text())
    w.live.stop()
    wait(lambda: w.live.result is not None)
    print("kept:", w.live_panel.message_text().splitlines()[0], "|", w.live_panel.stats_text())
    w.close()
    app.processEvents()
    return 0


if __name__ == "__main__":
    sys.exit(main())
