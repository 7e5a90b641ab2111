"""Start-up of the ``mofusion`` command, from process start: help, info, and 10 s of dance to a file.

    python bench/startup.py [--repeat 5] [--threads N] [--baseline DIR]

Each command runs as a fresh process, as a user types it. ``sample`` is timed from process start to the
output file written (its modification time; the process then prints and exits), and a second table splits
one in-process run of the same work into its phases. Figures are min-max over ``--repeat`` runs; the load
average is printed, since the machine is shared. ``--baseline DIR`` also times another checkout (e.g. an older
commit unpacked with ``git archive``) with the same commands, run by run in turn with this one, so both see the
same load. A benchmark prints; it never asserts.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import ROOT, load_average, table

SONG = ROOT / "assets" / "demo_song" / "escape_from_chaosland_excerpt.ogg"
PROMPT = "a person dances energetically"

PHASES = r"""
import time
t0 = time.perf_counter()
marks = []
def mark(name):
    marks.append((name, time.perf_counter()))
import sys, json
sys.path.insert(0, {root!r})
import torch; mark("import torch")
from core.pipeline import Pipeline; mark("import the pipeline (beyond torch)")
pipe = Pipeline.from_checkpoint(None, device="cpu"); mark("load the checkpoint")
music = pipe.music_condition({song!r}); mark("load the song, log-Mel")
req = pipe.request(300, music=music, text={text!r}, plant_feet=False); mark("encode the prompt" if {text!r} else "request")
res = pipe.sample(req); mark("sample (the defaults)")
from pathlib import Path
from core.cli import _write_outputs
_write_outputs(res.positions, pipe.fps, pipe.skeleton, Path({out!r}), {{}}); mark("write the .npz")
prev, rows = t0, []
for name, t in marks:
    rows.append([name, t - prev]); prev = t
print(json.dumps(rows))
"""


def _mofusion() -> list[str]:
    exe = shutil.which("mofusion")
    return [exe] if exe else [sys.executable, "-m", "core.cli"]


def _run(args: list[str], env: dict, out: Path | None = None, cwd: Path = ROOT) -> tuple[float, float | None]:
    if out is not None and out.exists():
        out.unlink()
    t0 = time.time()
    p = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600, cwd=cwd)
    wall = time.time() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed: {p.stderr[-1500:]}")
    written = out.stat().st_mtime - t0 if out is not None else None
    return wall, written


def _range(values, fmt="{:.2f}") -> str:
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None,
                    help="MOFUSION_THREADS for the commands (default: unset, the cores not already busy)")
    ap.add_argument("--baseline", help="another checkout to time beside this one (python -m core.cli in both)")
    args = ap.parse_args()
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}
    env.pop("MOFUSION_THREADS", None)
    if args.threads:
        env["MOFUSION_THREADS"] = str(args.threads)
    trees = [("this checkout", ROOT)] + ([("baseline", Path(args.baseline).resolve())] if args.baseline else [])
    tmp = Path(tempfile.mkdtemp(prefix="mofusion-startup-"))
    out = tmp / "dance.npz"

    def cases(tree: Path):
        cmd = _mofusion() if not args.baseline else [sys.executable, "-m", "core.cli"]
        song = tree / SONG.relative_to(ROOT)
        sample = cmd + ["sample", "--audio", str(song), "--seconds", "10", "--out", str(out), "--quiet"]
        return [("mofusion --help", cmd + ["--help"], None),
                ("mofusion info", cmd + ["info"], None),
                ("mofusion sample (10 s, the demo song)", sample, out),
                ("mofusion sample (10 s, the demo song, a prompt)", sample + ["--text", PROMPT], out)]
    print(f"# Start-up of the mofusion command\n\nmachine: {os.cpu_count()} cores; command: "
          f"`python bench/startup.py {' '.join(sys.argv[1:])}`; MOFUSION_THREADS "
          f"{env.get('MOFUSION_THREADS', 'unset')}; {args.repeat} runs each (after one untimed run)\n\n"
          f"at the start: {load_average()}\n")
    rows = []
    for i in range(len(cases(ROOT))):
        runs = {name: [] for name, _ in trees}
        for rep in range(args.repeat + 1):
            for name, tree in trees:
                label, argv, target = cases(tree)[i]
                r = _run(argv, {**env, "PYTHONPATH": str(tree)} if args.baseline else env, target, cwd=tree)
                if rep:                                     # the first round is untimed
                    runs[name].append(r)
        for name, _ in trees:
            label = cases(ROOT)[i][0] + (f" [{name}]" if args.baseline else "")
            target = cases(ROOT)[i][2]
            rows.append([label, _range([r[0] for r in runs[name]]),
                         "-" if target is None else _range([r[1] for r in runs[name]])])
    print(table(["command", "process wall time (s)", "process start to file written (s)"], rows))
    for text in (None, PROMPT):
        code = PHASES.format(root=str(ROOT), song=str(SONG), text=text, out=str(out))
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
        if p.returncode != 0:
            raise RuntimeError(p.stderr[-1500:])
        import json
        phases = json.loads(p.stdout.strip().splitlines()[-1])
        print(f"\n## phases of one in-process run{' with the prompt' if text else ''} (s)\n")
        print(table(["phase", "seconds"], [[n, f"{s:.2f}"] for n, s in phases] +
                    [["total (after the interpreter started)", f"{sum(s for _, s in phases):.2f}"]]))
    print(f"\nat the end: {load_average()}")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
