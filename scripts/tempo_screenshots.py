"""Screenshots of the real window with a song loading and with its tempo corrected (docs/screenshots/).

    xvfb-run -a -s "-screen 0 1280x720x24" python scripts/tempo_screenshots.py --song my_song.mp3 \
        --out docs/screenshots --tag 1280x720

Launches the editor on the bundled model with ``--song`` (default: the demo song) as ``mofusion-gui --audio``
does, grabs the screen (the X server's pixels, 3D view included) while the song loads (its name, its stage and
its early waveform), then generates an 8-second dance, halves the song's tempo and grabs it again.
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
    p.add_argument("--song", default=None, help="the song to open (default: the bundled demo song)")
    args = p.parse_args()
    from core.paths import demo_song
    app, w, _, out, tag = open_window(args, "mofusion_shots_", audio=args.song or demo_song())
    screen = app.primaryScreen()
    md = w.model

    def wait(cond, timeout=600.0):
        wait_for(app, cond, timeout)

    def settle(seconds):
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            app.processEvents()
            time.sleep(0.005)

    def shot(name):
        settle(0.5)
        path = out / f"{name}_{tag}.png"
        screen.grabWindow(0).save(str(path))
        print("wrote", path, "-", w.controls.audio_label.text(), "|", w.controls.tempo.label.text())

    wait(lambda: md.song_status.loading and w.timeline.pyramid is not None)
    w.generation.generate()                       # pressed before the song is ready: it says what it waits for
    shot("song_loading")
    wait(lambda: md.audio is not None and md.checkpoint is not None)
    wait(lambda: md.motion is not None)           # the generation asked for while loading
    w.model.update_settings(length_s=8.0)
    applied = []
    w.generation_applied.connect(applied.append)
    w.generation.generate()
    wait(lambda: applied)
    w.tempo.halve()
    w.display.seek(4.0)
    shot("tempo_corrected")
    w.close()
    app.processEvents()
    return 0


if __name__ == "__main__":
    sys.exit(main())
