"""``mofusion live``: a live session without a window (and ``--list``, the inputs by name)."""
from __future__ import annotations

import sys


def add_live_parser(sub) -> None:
    from core import names as N

    from . import LIVE_FULL_PASS_EVERY, LIVE_STEPS
    p = sub.add_parser("live", help="dance to a live input (a device, what this computer plays, or a file in "
                                    "real time), kept as a project")
    p.add_argument("--list", action="store_true", help="list the inputs by name and exit")
    p.add_argument("--input", help="an input from --list (a PulseAudio monitor such as null.monitor is what a sink "
                                   "plays), or file:PATH to play a file in real time")
    p.add_argument("--seconds", type=float, help="stop after this much input (default: until Ctrl-C)")
    p.add_argument("--out", help="the project to keep (FILE.mofusion; the audio goes beside it as FILE.wav)")
    p.add_argument("--style", default="", help="style prompt, e.g. 'waltz' or 'a person dances energetically'")
    p.add_argument("--checkpoint", help="checkpoint folder or .safetensors file (default: the bundled demo model)")
    p.add_argument("--steps", type=int, default=LIVE_STEPS, help=f"sampler steps a window (default {LIVE_STEPS})")
    p.add_argument("--full-pass-every", type=int, default=LIVE_FULL_PASS_EVERY,
                   help="the whole network every this many steps of a window and at its last, the finest level "
                        f"between (default {LIVE_FULL_PASS_EVERY}; 1: every step whole, slower)")
    p.add_argument("--seed", type=int, default=N.DEFAULT_SEED)
    p.add_argument("--rate", type=int, help="the input's sample rate (default: the device's own)")
    p.add_argument("--threads", type=int, help="torch threads (default: the cores not already busy)")
    p.add_argument("--device", default="cpu", help="cpu, cuda or auto")
    p.set_defaults(func=cmd_live)


def cmd_live(args) -> int:
    from pathlib import Path

    from .inputs import list_inputs, open_input
    from .session import LiveSessionError as CLIError  # a ValueError: `mofusion` prints it as an error
    if args.list:
        for i in list_inputs():
            print(f"{i.name}\t{i.description}, {i.channels} ch, {i.rate:g} Hz")
        print("file:PATH\tan audio file played in real time (a stand-in for a device)")
        return 0
    if not args.input or not args.out:
        raise CLIError("mofusion live needs --input NAME (see --list) and --out FILE.mofusion")
    if Path(args.out).suffix != ".mofusion":
        raise CLIError(f"--out {args.out}: a live session is kept as a project: name a .mofusion file")
    if args.seconds is not None and not 0 < args.seconds <= 3600:
        raise CLIError(f"--seconds must be more than 0 and at most 3600, got {args.seconds:g}")
    if not 1 <= args.steps <= 100:
        raise CLIError(f"--steps must be a whole number from 1 to 100 for a live session, got {args.steps}")
    if not 1 <= args.full_pass_every <= 100:
        raise CLIError(f"--full-pass-every must be a whole number from 1 to 100, got {args.full_pass_every}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    source = open_input(args.input, args.rate)
    from core.pipeline import Pipeline

    from .session import LiveOptions, LiveSession
    pipe = Pipeline.from_checkpoint(args.checkpoint, device=args.device, threads=args.threads)
    options = LiveOptions(style=pipe.checkpoint_config.as_prompt(args.style), seconds=args.seconds, steps=args.steps,
                          full_pass_every=args.full_pass_every, seed=args.seed)
    session = LiveSession(pipe, source, args.out, options)
    session.prepare()
    print(f"listening to {source.name} at {source.rate} Hz" +
          (f" for {args.seconds:g} s" if args.seconds else " (Ctrl-C stops)"), file=sys.stderr, flush=True)
    session.start()
    try:
        result = session.run_headless()
    except KeyboardInterrupt:
        session.stop()
        result = session.finish()
    for note in result.notes:
        print(f"mofusion: note: {note}", file=sys.stderr)
    track = [b for _, b in session.listener.tempo_track if b > 0]
    if track:
        print(f"tempo heard: {min(track):.0f}-{max(track):.0f} BPM", file=sys.stderr)
    if result.project is not None:
        print(f"kept {result.project} (the dance, {result.stats.frames} frames) and {result.wav} (the audio, "
              f"{session.heard_s:.1f} s)")
    rc = 0
    if result.error:
        print(f"mofusion: error: {result.error}", file=sys.stderr)
        rc = 2
    sys.stderr.flush()
    print(result.stats.line(), flush=True)
    return rc
