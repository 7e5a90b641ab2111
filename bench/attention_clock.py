"""Do a tempo-locked dance's attention maps lie on the song's clock?

    python bench/attention_clock.py [--songs 3] [--seconds 8] [--threads 2]

Each song (the ballroom pairs' test dances' songs, from the dance's start) is stretched so that its tempo
is 1.25x the style's reference tempo, and danced at the app's defaults (tempo lock on) with attention capture.
For each motion frame the ridge is the music key it attends most (mean over levels and heads, final step); its
offset is the distance between the ridge's song time and the frame's own. Beside it: the same dance's maps read
without the time map (the reference clock taken for the song's), and the dance made with the lock off. A
benchmark prints; it never asserts.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from _common import ROOT, load_average, machine, table

STYLES = {"C": "cha-cha", "R": "rumba", "T": "tango", "W": "waltz"}


def ridge_offsets(music_attention: np.ndarray, fps: float, audio_fps: float) -> np.ndarray:
    n = music_attention.shape[0]
    return np.abs(np.argmax(music_attention, axis=1) / audio_fps - np.arange(n) / fps)


def window_offsets(steps, fps: float, audio_fps: float) -> np.ndarray:
    """The ridge offsets of each window's last maps (a long dance is made window by window; a window's music keys
    start at its first song frame, so each window is measured on its own)."""
    last = {}
    for s in steps:
        st = getattr(s, "step", s)               # a long request's steps come wrapped with their window
        if st.attention is not None:
            last[getattr(s, "start_frame", 0)] = st.attention
    return np.concatenate([ridge_offsets(a.music_attention(), fps, audio_fps) for _, a in sorted(last.items())])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--songs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=8.0,
                    help="dance length (default 8: at 1.25x its reference-time request stays one window)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "attention_clock.md"))
    args = ap.parse_args(argv)
    import librosa

    from core.data.dance_corpus import TEST_DANCES
    from core.features import AudioClip, load_audio
    from core.features.audio import AUDIO_FPS
    from core.features.beats import song_tempo
    from core.paths import data_root
    from core.pipeline import Pipeline
    t0 = time.perf_counter()
    pipe = Pipeline.from_checkpoint(None, device="cpu", threads=args.threads)
    rows, summary = [], {"locked": [], "raw": [], "unlocked": []}
    root = data_root() / "dance" / "dance_with_melody"
    for name in list(TEST_DANCES)[: args.songs]:
        style = STYLES[name.split("_")[1]]
        cfg = json.loads((root / name / "config.json").read_text())
        song = load_audio(root / name / "audio.mp3")
        s = int(cfg["start_position"] / 25 * song.sr)
        y = song.samples[s: s + int((args.seconds * 1.6 + 4) * song.sr)]
        est = song_tempo(y, song.sr, style=style)
        prompt = pipe.checkpoint_config.prompt_of(style)      # "waltz" -> "a waltz", None where it has none
        ref = pipe.reference_tempo(prompt)
        rate = 1.25 * ref / est.bpm
        ys = librosa.effects.time_stretch(y, rate=rate).astype(np.float32)
        clip = AudioClip(samples=ys, sr=song.sr, path=None)
        music = pipe.music_condition(clip)
        n = int(round(args.seconds * pipe.fps))
        cells = [name, style, f"{est.bpm:.1f}", f"{rate:.3f}", f"{60 / np.median(np.diff(music.beats)):.1f}", f"{ref:.1f}"]
        for label, lock in (("locked", True), ("unlocked", False)):
            req = pipe.request(n, music, 0.0, prompt, tempo_lock=lock, capture_attention=True, seed=0)
            steps = list(pipe.stream(req))
            off = window_offsets(steps, pipe.fps, AUDIO_FPS)
            summary[label].append(float(np.median(off)))
            cells.append(f"{np.median(off):.3f}")
            if lock and not hasattr(steps[-1], "start_frame"):
                # the same maps before the time map: re-run the inner request at reference time
                inner = req.tempo_lock.inner(req)
                raw = [s for s in pipe.stream(inner) if s.attention is not None][-1].attention.music_attention()[:n]
                off_raw = ridge_offsets(raw, pipe.fps, AUDIO_FPS)
                summary["raw"].append(float(np.median(off_raw)))
                cells.append(f"{np.median(off_raw):.3f}")
            elif lock:
                cells.append("- (long: window by window)")
        rows.append(cells)
        print(f"{name} done ({time.perf_counter() - t0:.0f} s)", flush=True)
    text = "\n".join([
        "# Attention of tempo-locked dances on the song's clock", "",
        f"`python bench/attention_clock.py --songs {args.songs} --seconds {args.seconds:g} --threads {args.threads}`",
        "", "Median over a dance's frames of |ridge time - frame time| (s): the ridge is the music key a frame "
        "attends most (mean over levels and heads, final step).", "",
        table(["song", "style", "BPM at 1x", "stretch", "BPM tracked", "reference BPM", "locked, mapped",
               "locked, maps unmapped", "lock off"], rows), "",
        f"Median over songs: locked, mapped {np.median(summary['locked']):.3f} s; "
        + (f"unmapped {np.median(summary['raw']):.3f} s; " if summary["raw"] else
           "unmapped not measured (a long dance is made window by window; the tiny-model test checks it); ")
        + f"lock off {np.median(summary['unlocked']):.3f} s.", "",
        "The bundled model's music attention is local (`model.music_locality`, a 3 s band): its ridge runs along the "
        "diagonal on either clock, so this measure cannot tell the mapped maps from the unmapped ones. Where the "
        "ridge is on the beats, the two differ: `tests/diffusion/test_tempo_lock.py::"
        "test_the_attention_ridge_lies_on_the_songs_clock` checks that the mapped ridge sits on the song's beats "
        "(within one key) and the unmapped one does not.", "",
        f"{machine()}; {load_average()}; {time.perf_counter() - t0:.0f} s.", ""])
    print(text)
    from pathlib import Path
    Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
