"""The time of the requests users make at each step count and guidance interval, taking turns in the same rounds.

    python bench/guidance_interval.py [--threads 2] [--repeat 5] [--steps 14] [--guide-until 1.0,0.5,0.3]

10 s of the demo song (``bench/_requests.py``: the defaults, a prompt, a named style) at ``--steps`` DPM-Solver++
steps, each prompted request once per ``--guide-until`` value (``RequestSettings.guide_until``: the fraction of
the steps, from the noisiest, that run guidance's extra pass); the defaults have no prompt, so nothing to guide,
and run once. Prints the range and median of each over ``--repeat`` rounds after a warm-up
(:func:`_requests.round_robin`). The quality side of the same settings: ``bench/quality.py --steps S
--guide-until G``; both in ``bench/reports/ab/guidance_interval.md``. A benchmark prints; it never asserts.
"""
from __future__ import annotations

from _common import load_average, machine, table  # first: it puts the repository on sys.path

# isort: split

from _requests import SECONDS, bench_pipeline, round_robin, settings_parser  # noqa: E402


def main(argv=None) -> int:
    ap = settings_parser(__doc__.split("\n")[0], ("--steps", "14", "denoising steps"),
                         ("--guide-until", "1.0,0.5,0.3", "comma-separated fractions of the steps"))
    args = ap.parse_args(argv)
    pipe, requests, notes = bench_pipeline(args)
    fractions = [float(v) for v in args.guide_until.split(",")]
    args.steps = int(args.steps)
    jobs = {}
    for u in requests:
        if u.song != "demo song" or not u.lock:
            continue
        for g in fractions if u.text else fractions[:1]:
            options = {"steps": args.steps, "guide_until": g}

            def job(u=u, options=options):
                return pipe.sample(_with(pipe, u, options))
            jobs[(u.what, g if u.text else None)] = job
    print(f"{machine()}; {load_average()}", *notes, sep="\n")
    times = round_robin(jobs, args.repeat)
    rows = []
    for (what, g), ts in times.items():
        ts = sorted(ts)
        rows.append([what, "-" if g is None else f"{g:g}", f"{ts[0]:.2f}-{ts[-1]:.2f}", f"{ts[len(ts) // 2]:.2f}"])
    print(table(["request", "guide_until", "total (s)", "median (s)"], rows))
    print(f"at the end: {load_average()}")
    return 0


def _with(pipe, u, options):
    """``u``'s request made with ``options`` in its settings (the way ``Pipeline.request`` takes them)."""
    return pipe.request(int(round(SECONDS * pipe.fps)), music=u.music, music_start=u.start, text=u.text, **options)


if __name__ == "__main__":
    raise SystemExit(main())
