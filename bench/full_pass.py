"""The time of the requests users make with the whole network every k-th step, taking turns in the same rounds.

    python bench/full_pass.py [--threads 2] [--repeat 5] [--every 1,2,3]

10 s of each song of ``bench/_requests.py`` (the defaults, a prompt, a named style; the demo song and the far
song), each once per ``--every`` value (``RequestSettings.full_pass_every``: the steps between two whole passes
run the U-Net's finest level on the coarse levels' features of the last whole pass, as DeepCache does). Prints
the range and median of each over ``--repeat`` rounds after a warm-up (:func:`_requests.round_robin`), and the
share of a whole pass that the finest level's pass takes. The quality side of the same settings:
``bench/quality.py --full-pass-every K``; both in ``bench/reports/ab/full_pass.md``. A benchmark prints; it never
asserts.
"""
from __future__ import annotations

import time

from _common import load_average, machine, table  # first: it puts the repository on sys.path

# isort: split

import torch  # noqa: E402
from _requests import SECONDS, bench_pipeline, round_robin, settings_parser  # noqa: E402


def main(argv=None) -> int:
    ap = settings_parser(__doc__.split("\n")[0], ("--every", "1,2,3", "comma-separated values of full_pass_every"))
    args = ap.parse_args(argv)
    pipe, requests, notes = bench_pipeline(args)
    everies = [int(v) for v in args.every.split(",")]
    jobs = {}
    for u in requests:
        if not u.lock:
            continue
        for k in everies:
            def job(u=u, k=k):
                return pipe.sample(pipe.request(int(round(SECONDS * pipe.fps)), music=u.music, music_start=u.start,
                                                text=u.text, full_pass_every=k))
            jobs[(u.song, u.what, k)] = job
    print(f"{machine()}; {load_average()}", *notes, sep="\n")
    print(pass_shares(pipe, requests[0]))
    times = round_robin(jobs, args.repeat)
    rows = []
    for (song, what, k), ts in times.items():
        ts = sorted(ts)
        rows.append([what, song, str(k), f"{ts[0]:.2f}-{ts[-1]:.2f}", f"{ts[len(ts) // 2]:.2f}"])
    print(table(["request", "song", "full pass every", "total (s)", "median (s)"], rows))
    print(f"at the end: {load_average()}")
    return 0


def pass_shares(pipe, u, repeat: int = 20) -> str:
    """The network's whole pass and its finest level's pass (``reuse_deep``) timed on the inputs of ``u``'s first
    step, one and two rows."""
    captured = []

    def grab(_module, args, kwargs):
        if not captured:
            captured.append((args, dict(kwargs)))
    hook = pipe.model.register_forward_pre_hook(grab, with_kwargs=True)
    try:
        pipe.sample(pipe.request(int(round(SECONDS * pipe.fps)), music=u.music, music_start=u.start, text="a person dances"))
    finally:
        hook.remove()
    (x, t), kwargs = captured[0]
    kwargs.pop("reuse_deep", None)
    out = []
    with torch.inference_mode():
        for rows in (1, 2):
            kw = {k: (v[:rows] if isinstance(v, torch.Tensor) and v.ndim and v.shape[0] == x.shape[0] else v)
                  for k, v in kwargs.items() if k != "cache"}
            cache = {}
            ms = {}
            for reuse in (False, True, False, True):
                ts = []
                for _ in range(repeat):
                    t0 = time.perf_counter()
                    pipe.model(x[:rows], t[:rows], cache=cache, reuse_deep=reuse, **kw)
                    ts.append(time.perf_counter() - t0)
                ms[reuse] = 1e3 * sorted(ts)[len(ts) // 2]
            out.append(f"{rows} row(s) of {x.shape[-1]} frames: whole pass {ms[False]:.1f} ms, finest level "
                       f"{ms[True]:.1f} ms ({100 * ms[True] / ms[False]:.0f} %)")
    return "; ".join(out)


if __name__ == "__main__":
    raise SystemExit(main())
