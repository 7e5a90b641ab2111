"""The ``mofusion`` command: sample dances, train models, evaluate, inspect checkpoints."""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:        # numpy is imported where it is used: `mofusion --help` loads neither it nor torch
    import numpy as np

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
# Heavy modules (numpy, torch, the pipeline) are imported by the commands that use them, so that
# ``mofusion --help`` and ``mofusion info`` answer at once.


class CLIError(Exception):
    """A problem the user can fix; printed without a traceback."""


def _parse_frames(text: str, n_frames: int) -> list[int]:
    """'0,30,60' or '0:300:30' (start:stop:step) -> sorted frame indices inside the motion."""
    frames: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if ":" in part:
                bits = [int(b) if b else None for b in part.split(":")]
                frames.update(range(*slice(*bits).indices(n_frames)))
            else:
                frames.add(int(part))
        except ValueError:
            raise CLIError(f"--keyframe-frames: {part!r} is not a frame number or start:stop:step range") from None
    bad = [f for f in frames if not 0 <= f < n_frames]
    if bad:
        raise CLIError(f"--keyframe-frames: frame(s) {bad[:5]} lie outside the {n_frames}-frame motion")
    return sorted(frames)


def _load_reference_motion(path: str, fps: float, skeleton):
    """A motion to take keyframes, seed frames or a warm start from: the editor's loader (our NPZ resampled to
    the model's fps, or any supported mocap file)."""
    from core.data.reference_motion import ReferenceMotionError, load_reference_motion
    _regular_file("motion file", path)
    try:
        return load_reference_motion(path, fps, skeleton)
    except ReferenceMotionError as e:
        raise CLIError(str(e)) from None


def _fit_length(positions: np.ndarray, n_frames: int) -> np.ndarray:
    import numpy as np

    if positions.shape[0] >= n_frames:
        return positions[:n_frames]
    pad = np.repeat(positions[-1:], n_frames - positions.shape[0], axis=0)
    return np.concatenate([positions, pad], axis=0)


def _regular_file(option: str, value: str) -> None:
    """Refuse a path that is missing or not a regular file (a FIFO, a folder, /dev/zero), saying which."""
    from core.limits import check_regular_file
    if not os.path.exists(value):
        raise CLIError(f"{option} {value}: no such file")
    check_regular_file(value, f"{option} {value}", CLIError)


def _check_sample_args(args) -> None:
    """Every request argument checked against :mod:`core.limits` before anything is loaded or allocated,
    so a bad one is reported at once, not after the model loads or the progress bar starts."""
    import math

    from core import limits as L

    def number(name: str, value, low: float, high: float, low_open: bool = False) -> None:
        ok = isinstance(value, (int, float)) and math.isfinite(value) and (value > low if low_open else value >= low) \
            and value <= high
        if not ok:
            raise CLIError(f"{name} must be {'more than' if low_open else 'at least'} {low:g} and at most "
                           f"{high:g}, got {value:g}")

    if args.seconds is not None:
        number("--seconds", args.seconds, 0.0, L.REQUEST_SECONDS, low_open=True)
        if args.candidates * args.seconds > L.CANDIDATE_SECONDS:
            raise CLIError(f"--candidates {args.candidates} x --seconds {args.seconds:g} is "
                           f"{args.candidates * args.seconds:g} s of motion; the limit is {L.CANDIDATE_SECONDS:g} s")
    number("--start", args.start, 0.0, L.AUDIO_SECONDS)
    _request_settings(args)         # the request's own settings, checked as every request's are
    if not 0 <= args.seed_frames <= L.REQUEST_FRAMES:
        raise CLIError(f"--seed-frames must be a whole number from 0 to {L.REQUEST_FRAMES}, got {args.seed_frames}")
    if args.text is not None and len(args.text) > L.TEXT_CHARS:
        raise CLIError(f"--text is {len(args.text):,} characters long; the limit is {L.TEXT_CHARS:,}")
    if args.keyframe_frames is not None and len(args.keyframe_frames) > L.TEXT_CHARS:
        raise CLIError(f"--keyframe-frames is {len(args.keyframe_frames):,} characters long; the limit is "
                       f"{L.TEXT_CHARS:,}")
    for name, value in (("--audio", args.audio), ("--keyframes", args.keyframes),
                        ("--seed-motion", args.seed_motion), ("--warm-start", args.warm_start)):
        if value:
            _regular_file(name, value)
    if args.checkpoint and not Path(args.checkpoint).is_dir():
        _regular_file("--checkpoint", args.checkpoint)
    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".bvh"):
        raise CLIError(f"--out {out}: choose a .npz or .bvh file name")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CLIError(f"--out {out}: cannot create the folder {out.parent} ({e.strerror or e})") from None
    if not os.access(out.parent, os.W_OK):
        raise CLIError(f"--out {out}: the folder {out.parent} is not writable")


def _request_settings(args):
    """The sampling settings the options ask for; a bad one is a :class:`CLIError` naming its option."""
    from core.request_settings import from_options

    return from_options(args, fail=CLIError)


def _bpm(text: str) -> float:
    from core.limits import TEMPO_BPM
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--bpm {text!r} is not a number of beats per minute") from None
    if not TEMPO_BPM[0] <= v <= TEMPO_BPM[1]:
        raise argparse.ArgumentTypeError(f"--bpm {text}: a tempo is {TEMPO_BPM[0]:g} to {TEMPO_BPM[1]:g} BPM")
    return v


def cmd_sample(args) -> int:
    _check_sample_args(args)
    from tqdm import tqdm

    from core.constraints import Constraint
    from core.pipeline import Pipeline

    pipe = Pipeline.from_checkpoint(args.checkpoint, device=args.device)
    fps = pipe.fps
    music = None
    if args.audio:
        music = pipe.music_condition(args.audio, style=pipe.style_of(args.text))   # beats at its level
        if music.clip is not None and music.clip.is_silent:
            # as in the editor: a silent song has no beat, and the dance follows its style's tempo
            print(f"note: {args.audio} is silent: it has no beat, so the dance follows its style's tempo",
                  file=sys.stderr)
        if args.bpm is not None:
            # the user's tempo, as the editor's tempo field gives it: the lock, the rhythm and the report use it
            from core.editing.tempo import corrected_beats, retimed_music
            if pipe.has_music and pipe.model.cfg.rhythm_dim:
                music.rhythm_track()               # made from the audio (with chroma) before it is retimed
            music = retimed_music(music, corrected_beats(music.beats, args.bpm, music.duration))
        if not pipe.has_music:
            print("note: this model has no music conditioning; --audio is used for the beat report only", file=sys.stderr)
    # not asked (None), the default applies where it can run (Pipeline.request); asked for, it must be able to
    if args.bpm is not None and music is None:
        raise CLIError("--bpm sets the song's tempo: give --audio too")
    if args.tempo_lock and (music is None or not pipe.checkpoint_config.tempo_lock_available):
        raise CLIError("--tempo-lock needs --audio and a model trained with its styles' tempi"
                       + ("" if music is None else f" ({args.checkpoint or 'the bundled model'} has none)"))
    if args.seconds is None:
        if music is None:
            raise CLIError("give --seconds (or --audio to dance to the whole song)")
        args.seconds = max(0.0, music.duration - args.start)
    n_frames = int(round(args.seconds * fps))
    if n_frames < 1:
        raise CLIError(f"--seconds {args.seconds} gives no frame at {fps:g} fps")

    constraint = None
    warm = None
    if args.keyframes:
        ref = _fit_length(_load_reference_motion(args.keyframes, fps, pipe.skeleton), n_frames)
        frames = _parse_frames(args.keyframe_frames or f"0:{n_frames}:30", n_frames)
        constraint = Constraint.keyframes(ref, frames)
    if args.seed_motion:
        ref = _load_reference_motion(args.seed_motion, fps, pipe.skeleton)
        n_seed = min(args.seed_frames, ref.shape[0], n_frames)
        seed_c = Constraint.seed_frames(_fit_length(ref, n_frames), n_seed)
        constraint = seed_c if constraint is None else constraint.merge(seed_c)
    if args.warm_start:
        warm = _fit_length(_load_reference_motion(args.warm_start, fps, pipe.skeleton), n_frames)

    settings = _request_settings(args)
    request = pipe.request(n_frames, music=music, music_start=args.start, text=args.text,
                           settings=settings, constraint=constraint, warm_start=warm)
    t0 = time.perf_counter()
    bar = tqdm(desc="denoising", unit="step", disable=args.quiet, dynamic_ncols=True)

    def progress(step):
        total = getattr(step, "total", None)
        if total and bar.total != total:
            bar.total = total
        bar.update(1)

    result = pipe.sample(request, progress=progress)
    bar.close()
    elapsed = time.perf_counter() - t0
    from core.rig import on_rig
    # one motion for every file: the rig closest to the generated motion, which a BVH plays back exactly (the
    # editor shows the same); the NPZ holds its positions, so an NPZ and a BVH of one request are one dance
    offsets = None
    if constraint is not None and constraint.mask.all(axis=1).any():
        # keys or seed poses (an earlier export: the forward kinematics of a rig) fix the rig, so they stay exact
        import numpy as np

        from core.rig import fit_rig
        poses = np.asarray(constraint.values, np.float64)[constraint.mask.all(axis=1)]
        offsets = fit_rig(poses, pipe.skeleton).offsets
    rig = on_rig(result.positions, pipe.skeleton, offsets)
    written = _write_outputs(rig.positions, fps, pipe.skeleton, Path(args.out), rig.offsets, meta={
        "checkpoint": pipe.path, "audio": args.audio, "text": args.text, "seed": settings.seed,
        "sampler": settings.sampler, "steps": settings.steps, "guidance": settings.guidance_music,
        "music_start": args.start, "rig_error_mean_m": rig.error_mean_m, "rig_error_max_m": rig.error_max_m,
        "generated_bone_std_m": rig.generated_bone_std_m})
    if not args.quiet:
        from core.plausibility import judge
        print(f"{result.positions.shape[0]} x {n_frames} frames in {elapsed:.2f} s -> {', '.join(map(str, written))}")
        print(f"bones as generated: std {1000 * rig.generated_bone_std_m:.1f} mm; on the rig: fit error mean "
              f"{1000 * rig.error_mean_m:.1f} mm, max {1000 * rig.error_max_m:.1f} mm")
        print(f"candidate 0: {judge(rig.positions[0], pipe.skeleton, fps).line()}")
        if result.inbetween_by:
            from core.names import JOINED_BY
            k = result.positions.shape[0]
            print(f"keys joined by {JOINED_BY[result.inbetween_by]} (candidate 0)"
                  + (f"; candidates 1-{k - 1} add the dance's texture (--inbetween-strength "
                     f"{settings.inbetween_strength:g})" if k > 1 else ""))
        if music is not None:
            _print_beat_report(result.positions, music, args.start, args.seconds, fps)
    return 0


def _print_beat_report(positions, music, start: float, seconds: float, fps: float) -> None:
    """The beat alignment of each candidate, with a note where the song does not cover the dance."""
    from core.metrics.beat_alignment import bas_bailando, bas_fact
    uncovered = start + seconds - music.duration
    if uncovered > 0.5 / fps:
        print(f"note: the song ends {music.duration:.2f} s in; the last {min(uncovered, seconds):.2f} s of the "
              "dance has no music")
    beats = music.beats[(music.beats >= start) & (music.beats < start + seconds)] - start
    if beats.size == 0:
        print("note: no beat of the song falls inside the dance: no beat alignment to report")
        return
    for i, pos in enumerate(positions):
        print(f"candidate {i}: BAS (FACT) {bas_fact(pos, beats, fps):.3f}, "
              f"BAS (Bailando) {bas_bailando(pos, beats, fps):.3f}")


def _write_outputs(positions: np.ndarray, fps: float, skeleton, out: Path, rig_offsets, meta: dict) -> list[Path]:
    from core.io.bvh_export import positions_to_bvh
    from core.io.npz import save_motion_npz
    out.parent.mkdir(parents=True, exist_ok=True)
    paths = [out] if positions.shape[0] == 1 else [out.with_name(f"{out.stem}_{i}{out.suffix}")
                                                     for i in range(positions.shape[0])]
    ext = out.suffix.lower()
    for p, motion in zip(paths, positions, strict=True):
        if ext == ".npz":
            save_motion_npz(p, motion, fps, skeleton, **{k: v for k, v in meta.items() if v is not None})
        elif ext == ".bvh":
            positions_to_bvh(motion, skeleton, fps, p, rest_offsets=rig_offsets)
        else:
            raise CLIError(f"--out {out}: choose a .npz or .bvh file name")
    return paths


def cmd_train(args) -> int:
    from core.train.config import TrainConfig
    from core.train.run import train_from_config
    cfg = TrainConfig.load(args.config)
    if args.device:
        cfg.run.device = args.device
    if args.steps:
        cfg.optim.steps = args.steps
    out = Path(args.out or Path("runs") / cfg.name)
    train_from_config(cfg, out, progress=not args.quiet)
    print(f"trained model: {out / 'final'}")
    return 0


def cmd_info(args) -> int:
    # the config and card only: importing torch to build tensors nobody looks at took seconds
    from core.io.checkpoint import load_checkpoint_config
    from core.paths import demo_checkpoint
    path = Path(args.checkpoint) if args.checkpoint else demo_checkpoint()
    config, card = load_checkpoint_config(path)
    summary = {k: config.get(k) for k in ("fps", "model", "schedule", "training")}
    summary["skeleton"] = config["skeleton"]["name"]
    summary["conditioning"] = {k: v for k, v in config["conditioning"].items() if k in ("music", "text", "window")}
    print(json.dumps(summary, indent=2))
    if card and args.card:
        print(card)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from core.request_settings import add_options  # torch-free, like the rest of --help

    p = argparse.ArgumentParser(prog="mofusion", description="MoFusion: diffusion-based dance and motion synthesis")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("sample", help="generate motion from music and/or text")
    s.add_argument("--checkpoint", help="checkpoint folder or .safetensors file (default: the bundled demo model)")
    s.add_argument("--audio", help="song to dance to (wav, flac, ogg, mp3)")
    s.add_argument("--start", type=float, default=0.0, help="song time in seconds where the dance starts")
    s.add_argument("--text", help="text prompt, e.g. 'a person dances energetically'")
    s.add_argument("--seconds", type=float, help="length of the motion (default: the rest of the song)")
    s.add_argument("--bpm", type=_bpm, help="the song's tempo in BPM, where the one found in the audio is wrong "
                   "(e.g. half or double): the tempo lock, the rhythm channels and the beat report follow it")
    s.add_argument("--keyframes", help="motion file whose frames --keyframe-frames are pinned (in-betweening)")
    s.add_argument("--keyframe-frames", help="frames to pin, e.g. '0,30,60' or '0:300:30'")
    s.add_argument("--seed-motion", help="motion file whose first --seed-frames frames are pinned (forecasting)")
    s.add_argument("--seed-frames", type=int, default=40)
    s.add_argument("--warm-start", help="motion file to start from (small edits cost a fraction of a run)")
    # the request's settings, each as RequestSettings declares it (--sampler, --steps, ..., --strength)
    add_options(s)
    s.add_argument("--device", default="auto", help="auto, cpu, cuda, cuda:N or mps")
    s.add_argument("--out", required=True, help="output .npz or .bvh (one file per candidate)")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_sample)

    t = sub.add_parser("train", help="train a model from a JSON config (resumes an interrupted run)")
    t.add_argument("--config", required=True)
    t.add_argument("--out", help="run folder (default runs/<config name>)")
    t.add_argument("--steps", type=int, help="override the number of steps")
    t.add_argument("--device", help="override the device")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=cmd_train)

    from core.evaluation.cli import add_eval_parser
    add_eval_parser(sub)
    from core.live.cli import add_live_parser
    add_live_parser(sub)

    i = sub.add_parser("info", help="show a checkpoint's configuration and model card")
    i.add_argument("--checkpoint")
    i.add_argument("--card", action="store_true", help="print the model card too")
    i.set_defaults(func=cmd_info)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    rc = _run(args)
    if argv is None and args.func is cmd_sample:
        # From the command line, `sample` leaves without the interpreter's teardown of torch's modules, which
        # took 0.7 s on a 2-core CPU after the work was done: its files are written and closed by now.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    return rc


def _run(args) -> int:
    try:
        return args.func(args)
    except (CLIError, ValueError, OSError, KeyError) as e:     # OSError: e.g. a full disk while writing
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"mofusion: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mofusion: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
