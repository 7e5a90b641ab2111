"""The choices and defaults of a generation request, declared once and importable without torch.

The CLI's choices and defaults, the editor's menus and settings, the sampler's checks and the evaluation's
settings all read them here (``core.request_settings.RequestSettings`` is the request type built on them).
"""
from __future__ import annotations

# the solvers of the reverse diffusion (core.diffusion.schedulers)
DDPM, DDIM, DPMPP, UNIPC = "ddpm", "ddim", "dpmpp", "unipc"
SAMPLERS = (DPMPP, UNIPC, DDIM, DDPM)     # in the order the interface offers them: the few-step solvers first
SCHEDULERS = SAMPLERS                     # the sampler's word for the same names

# how pins are imposed (core.diffusion.sampler.SampleRequest.enforcement)
PROPAGATE, REPLACE_XT, REPLACE_X0 = "propagate", "replace_xt", "replace_x0"
ENFORCEMENTS = (PROPAGATE, REPLACE_XT, REPLACE_X0)

# the defaults of a request: the app, the CLI, the sampler and the evaluation's generation
DEFAULT_SAMPLER = DPMPP
DEFAULT_STEPS = 14
DEFAULT_ETA = 0.0                 # DDIM's stochasticity (0: the deterministic ODE sampler)
# guidance weights (1.0 = plain conditioning, no extra pass): plain on the music, so a dance without a prompt
# is one network pass a step (bench/reports/ab/stage4_levers.md: in-betweening, bones, feet and root were better
# at 1.0 than at 2.5), guided on a prompt, which at 1.0 lost the style it asked for
DEFAULT_GUIDANCE_MUSIC = 1.0
DEFAULT_GUIDANCE_TEXT = 2.5
# the fraction of the steps, from the noisiest, that are guided (the rest: one pass, every condition on);
# guidance decides what is danced at high noise, the late steps refine detail (Kynkaanniemi et al. 2024)
DEFAULT_GUIDE_UNTIL = 1.0
# the whole network every this many steps, the steps between on the coarse levels' features of the last whole
# pass (DeepCache, Ma et al. 2024; core.model.unet)
DEFAULT_FULL_PASS_EVERY = 1
DEFAULT_SEED = 0
DEFAULT_CANDIDATES = 1
DEFAULT_ENFORCEMENT = PROPAGATE
DEFAULT_IMPUTE_UNTIL = 1.0        # the fraction of the steps that impose the pins
DEFAULT_FADE_FRAMES = 15          # how far beyond a pin a propagated correction fades out
DEFAULT_WARM_STRENGTH = 0.5       # a warm start is re-noised to about this fraction of the schedule
# keys joined by a model with an in-betweener: its estimate re-noised to this fraction of the schedule, the
# diffusion adding the dance's texture on top (1.0: the diffusion alone, from noise; bench/inbetween.py)
DEFAULT_INBETWEEN_STRENGTH = 0.35
DEFAULT_RIGID = False
DEFAULT_PLANT_FEET = True         # each foot held during its contacts (core.foot_cleanup); pins stay exact
DEFAULT_TEMPO_LOCK = True          # where the model knows its styles' tempi and there is music

# how keys at both ends were joined (core.inbetweening's choice), as the CLI and the status line say it
JOINED_BY = {"in-betweener": "the in-betweener's most likely in-between",
             "hermite": "a Hermite curve (the keys say this motion is unlike the in-betweener's dances)",
             "linear": "straight lines (the keys say this motion is unlike the in-betweener's dances)"}
