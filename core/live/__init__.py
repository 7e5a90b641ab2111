"""Live mode: dance to what is playing now (issue 25).

An input (a PortAudio device, a PulseAudio source such as a sink's monitor, or a file played in real time) is
heard through a rolling, past-only analysis (:mod:`.listen`, the tempo behind one adapter in :mod:`.tempo`);
the dance is generated in short windows just behind it, each forecast from the last generated frames and
tempo-locked to the live tempo (:mod:`.session`), played on the input's audio clock (:mod:`.player`) and kept as
an ordinary project with the captured audio beside it (:mod:`.keep`). ``mofusion live`` (:mod:`.cli`) runs it
without a window; the editor's live panel runs the same :class:`~.session.LiveSession`.

Nothing here imports Qt; sounddevice is imported inside :mod:`.inputs`' functions only (importing ``core``
never loads it: ``tests/test_architecture.py``).
"""

LIVE_STEPS = 4      # sampler steps a live window (DPM-Solver++): here so that `mofusion --help` imports nothing
# the whole network at steps 0 and 3 of a live window's 4, its finest level at 1 and 2 (RequestSettings.full_pass_every):
# through the window p95 460-484 ms against 589-729 ms every step whole, every take a person's and stable over 180 s
# (bench/reports/live.md); offline requests keep every step whole, where the feet and the style heard in the music
# hold only so (bench/reports/ab/full_pass.md)
LIVE_FULL_PASS_EVERY = 3
