"""The requests users make, as ``bench/sampler.py`` and ``bench/peers.py`` time them.

10 s of dance to a song at the request defaults (``core.names``, ``RequestSettings``: tempo lock on, foot
cleanup on), made as the app makes them: the song loaded and conditioned once, as opening it does (outside the
timing; its beats from its tempo map, at the prompt's style's level as the CLI asks for them), then
``Pipeline.request`` and ``Pipeline.sample`` timed together (the time map, the music at reference time, the text
embedding, the sampling, the warp back, the cleanup). Three requests on each of two songs:

- the defaults: no prompt, so the dance is made at all the training dances' median tempo;
- a prompt (:data:`PROMPT`): text guidance, one row more a step, at the same tempo;
- a named style (:data:`STYLE`, the style menu's prompt): the same guidance, at the style's own tempo.

The songs: the bundled demo excerpt (135 BPM) and :data:`FAR_SONG` from the shared data (150 BPM by its
``notes.mid``, far from the reference: the waltz's lock there reaches its rate limit). The request of the former
benchmarks, the demo song without the lock and without a prompt, stays as a reference row.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

from core.paths import data_root, demo_song

SECONDS = 10.0
PROMPT = "a person dances"
STYLE = "a waltz"
FAR_SONG = ("metal_madness", "music/sectoid/metal_madness/mix.ogg", 30.0)     # name, path under the data, start (s)


@dataclass
class UserRequest:
    song: str
    what: str
    text: str | None
    lock: bool
    start: float
    music: object          # the song's MusicCondition, made once

    def make(self, pipe):
        options = {} if self.lock else {"tempo_lock": False}
        return pipe.request(int(round(SECONDS * pipe.fps)), music=self.music, music_start=self.start,
                            text=self.text, **options)

    def run(self, pipe, step_times: list | None = None):
        """What is timed: the request made and sampled (``step_times``: the seconds between steps appended)."""
        if step_times is None:
            return pipe.sample(self.make(pipe))
        last = [time.perf_counter()]

        def progress(_step):
            now = time.perf_counter()
            step_times.append(now - last[0])
            last[0] = now
        return pipe.sample(self.make(pipe), progress=progress)


def user_requests(pipe) -> tuple[list[UserRequest], list[str]]:
    """The requests, and notes on what could not be made (the shared data missing)."""
    from core.features import load_audio
    songs, notes = [("demo song", demo_song(), 0.0)], []
    far = data_root() / FAR_SONG[1]
    if far.is_file():
        songs.append((f"{FAR_SONG[0]} (150 BPM)", far, FAR_SONG[2]))
    else:
        notes.append(f"{far} is missing: the far song's rows are left out")
    out = []
    for song, path, start in songs:
        clip = load_audio(path)
        conds = {}
        for what, text in (("defaults (tempo lock)", None), (f"prompt {PROMPT!r}", PROMPT),
                           (f"named style {STYLE!r}", STYLE)):
            style = pipe.style_of(text)
            if style not in conds:
                conds[style] = pipe.music_condition(clip, style=style)
            out.append(UserRequest(song, what, text, True, start, conds[style]))
        if song == "demo song":
            reference = UserRequest(song, "reference: no lock, no prompt", None, False, start, conds[None])
    out.append(reference)
    return out, notes


def describe(pipe, u: UserRequest) -> tuple[int, int]:
    """(frames the network generates, rows a step) of a request: a locked one is made at its reference tempo."""
    from core.diffusion.guidance import plan_guidance
    r = u.make(pipe)
    frames = r.tempo_lock.time_map.n_ref if r.tempo_lock is not None else r.n_frames
    rows = plan_guidance(pipe.has_music, bool(u.text) and pipe.has_text, r.settings.guidance_music,
                         r.settings.guidance_text).n_passes
    return int(frames), int(rows) * int(r.settings.candidates)


def settings_parser(description: str, *options) -> argparse.ArgumentParser:
    """The command line of a benchmark that times :func:`user_requests` at several settings: ``--threads``,
    ``--repeat`` and ``--checkpoint``, then each ``(flag, default, help)`` of ``options`` (a comma-separated
    list of values)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--checkpoint", default=None, help="default: the bundled demo model")
    for flag, default, help_ in options:
        ap.add_argument(flag, default=default, help=help_)
    return ap


def bench_pipeline(args):
    """The pipeline of ``args.checkpoint`` on ``args.threads`` threads, and the requests users make of it."""
    from core.device import configure_threads
    from core.pipeline import Pipeline
    configure_threads(args.threads)
    pipe = Pipeline.from_checkpoint(args.checkpoint)
    return (pipe, *user_requests(pipe))


def round_robin(jobs: dict, repeat: int) -> dict[str, list[float]]:
    """Wall times of each job (name -> callable) over ``repeat`` rounds after one untimed round, the jobs taking
    turns within each round so that all of them see the same load."""
    times: dict[str, list[float]] = {k: [] for k in jobs}
    for rnd in range(repeat + 1):
        for name, fn in jobs.items():
            t0 = time.perf_counter()
            fn()
            if rnd:
                times[name].append(time.perf_counter() - t0)
    return times


def ratio_range(base: list[float], ours: list[float], paired: bool = False) -> str:
    """``base / ours``: round by round where the two took turns in the same rounds (``paired``, from
    :func:`round_robin`), else from its lowest (the slowest of ours) to its highest."""
    if paired:
        r = [b / o for b, o in zip(base, ours, strict=True)]
        lo, hi = min(r), max(r)
    else:
        lo, hi = min(base) / max(ours), max(base) / min(ours)
    return f"{lo:.1f}x" if f"{lo:.1f}" == f"{hi:.1f}" else f"{lo:.1f}-{hi:.1f}x"
