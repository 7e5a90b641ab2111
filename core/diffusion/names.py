"""Names the sampler accepts, declared once and importable without torch (the editor offers them before the
engine has loaded)."""
SCHEDULERS = ("ddpm", "ddim", "dpmpp", "unipc")
ENFORCEMENTS = ("propagate", "replace_xt", "replace_x0")
