"""One request type: its defaults and choices come from core.names, and every way in (the CLI, ``mofusion eval``,
the editor's settings, the dance checks, Pipeline.request) starts from them."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from core import names as N
from core.cli import CLIError, _request_settings, build_parser
from core.diffusion.sampler import SampleRequest
from core.editing.settings import GenerationSettings
from core.evaluation import EvalItem, EvalSettings, EvaluationError, evaluate_checkpoint
from core.evaluation.dance import DanceCheckSettings
from core.request_settings import CHECKED, SETTINGS, RequestError, RequestSettings
from core.testing import make_tiny_checkpoint, rest_pose

SAMPLING = ("sampler", "steps", "eta", "guidance_music", "guidance_text", "guide_until", "full_pass_every", "seed",
            "candidates", "enforcement", "impute_until", "warm_strength", "inbetween_strength")


def _parser_action(parser, dest: str, command: str):
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    return next(a for a in sub._actions if a.dest == dest)


def test_request_settings_defaults_are_the_names():
    s = RequestSettings()
    assert (s.sampler, s.steps, s.eta, s.guidance_music, s.guidance_text, s.seed, s.candidates, s.enforcement,
            s.impute_until, s.warm_strength, s.rigid, s.plant_feet, s.tempo_lock, s.guide_until, s.full_pass_every) == (
        N.DEFAULT_SAMPLER, N.DEFAULT_STEPS, N.DEFAULT_ETA, N.DEFAULT_GUIDANCE_MUSIC, N.DEFAULT_GUIDANCE_TEXT, N.DEFAULT_SEED,
        N.DEFAULT_CANDIDATES, N.DEFAULT_ENFORCEMENT, N.DEFAULT_IMPUTE_UNTIL, N.DEFAULT_WARM_STRENGTH,
        N.DEFAULT_RIGID, N.DEFAULT_PLANT_FEET, N.DEFAULT_TEMPO_LOCK, N.DEFAULT_GUIDE_UNTIL, N.DEFAULT_FULL_PASS_EVERY)
    assert N.DEFAULT_SAMPLER in N.SAMPLERS and N.DEFAULT_ENFORCEMENT in N.ENFORCEMENTS


def test_sampler_editor_and_checks_start_from_the_same_defaults():
    assert SampleRequest(n_frames=1).settings == RequestSettings()
    g = GenerationSettings()
    assert g.sampling == RequestSettings()
    assert {k: g.to_dict()[k] for k in RequestSettings.field_names()} == RequestSettings().to_dict()
    e = EvalSettings().request()
    assert e == RequestSettings(plant_feet=False)       # the suite measures the network's own motion
    c = DanceCheckSettings()
    assert c.request() == RequestSettings(plant_feet=False)   # the checks plant the feet themselves
    with pytest.raises(EvaluationError, match="evaluation settings: sampling must be RequestSettings"):
        EvalSettings(sampling={"sampler": "euler"})
    eval_args = build_parser().parse_args(["eval", "--out", "x", "--sampler", "ddim", "--guidance", "2", "--plant-feet"])
    from core.request_settings import from_options
    assert from_options(eval_args) == RequestSettings(sampler=N.DDIM, guidance_music=2.0, plant_feet=True)


def test_cli_defaults_and_choices_are_the_names(tmp_path):
    parser = build_parser()
    args = parser.parse_args(["sample", "--out", str(tmp_path / "a.npz")])
    assert _request_settings(args) == RequestSettings()
    for command in ("sample", "eval"):
        assert tuple(_parser_action(parser, "sampler", command).choices) == N.SAMPLERS
        assert tuple(_parser_action(parser, "enforcement", command).choices) == N.ENFORCEMENTS
    e = parser.parse_args(["eval", "--out", str(tmp_path)])
    assert (e.sampler, e.steps, e.eta, e.guidance_music, e.enforcement, e.seed) == (
        N.DEFAULT_SAMPLER, N.DEFAULT_STEPS, N.DEFAULT_ETA, N.DEFAULT_GUIDANCE_MUSIC, N.DEFAULT_ENFORCEMENT, N.DEFAULT_SEED)
    # every field is an option of `mofusion sample`, with its declared flag, range and default
    sample = next(a for a in parser._actions if a.dest == "command").choices["sample"]
    for name, s in SETTINGS.items():
        for flag in (s.flag, s.off_flag):
            if flag:
                assert next(a for a in sample._actions if flag in a.option_strings).dest == name
    got = parser.parse_args(["sample", "--out", "a.npz", "--steps", "7", "--text-guidance", "3", "--no-plant-feet",
                             "--impute-until", "0.5", "--strength", "0.25", "--no-tempo-lock"])
    assert _request_settings(got) == RequestSettings(steps=7, guidance_text=3.0, plant_feet=False, impute_until=0.5,
                                                     warm_strength=0.25, tempo_lock=False)


def test_checks_and_ranges_come_from_the_declaration_and_the_limits():
    from core import limits as L
    assert CHECKED == tuple(n for n, s in SETTINGS.items() if s.kind != "switch") == SAMPLING
    assert (SETTINGS["steps"].high, SETTINGS["candidates"].high, SETTINGS["seed"].high,
            SETTINGS["guidance_music"].high) == (L.STEPS, L.CANDIDATES, L.SEED, L.GUIDANCE)
    assert SETTINGS["sampler"].choices == N.SAMPLERS and SETTINGS["enforcement"].choices == N.ENFORCEMENTS
    with pytest.raises(RequestError, match="candidates must be a whole number from 1 to 256, got 257"):
        RequestSettings(candidates=L.CANDIDATES + 1)


@pytest.mark.parametrize("field,value,words", [
    ("sampler", "euler", "unknown sampler 'euler'; choose one of " + ", ".join(N.SAMPLERS)),
    ("steps", 0, "steps must be a whole number from 1 to 1000, got 0"),
    ("full_pass_every", 0, "full_pass_every must be a whole number from 1 to 1000, got 0"),
    ("guidance_text", float("nan"), "guidance_text must be at least 0 and at most 20, got nan"),
    ("warm_strength", 0.0, "warm_strength must be more than 0 and at most 1, got 0"),
    ("enforcement", "inpaint", "unknown enforcement 'inpaint'"),
    ("plant_feet", 1, "plant_feet must be True or False"),
])
def test_bad_settings_are_named_in_each_callers_words(field, value, words):
    from core.diffusion.sampler import validate_request
    with pytest.raises(RequestError, match=words):
        RequestSettings(**{field: value})
    with pytest.raises(ValueError, match="SampleRequest.settings must be RequestSettings"):
        validate_request(SampleRequest(n_frames=4, settings={field: value}), n_joints=22)


def test_cli_names_the_option():
    args = build_parser().parse_args(["sample", "--out", "a.npz", "--strength", "0", "--guidance", "3"])
    with pytest.raises(CLIError, match="--strength must be more than 0 and at most 1, got 0"):
        _request_settings(args)


def test_pipeline_request_takes_the_settings_and_overrides(tmp_path):
    from core.pipeline import Pipeline
    pipe = Pipeline.from_checkpoint(make_tiny_checkpoint(tmp_path, window=32), device="cpu", threads=1)
    base = pipe.request(8)
    assert base.plant_feet is not None and base.rigid_parents is None       # the defaults: feet planted
    req = pipe.request(8, settings=RequestSettings(steps=3, rigid=True, plant_feet=False), seed=5)
    assert (req.settings.steps, req.settings.seed, req.plant_feet, req.rigid_parents) == (
        3, 5, None, tuple(pipe.skeleton.parents))


def test_evaluation_generates_through_pipeline_request(tmp_path):
    from core.pipeline import Pipeline

    class Counting(Pipeline):
        requests: list = []

        def request(self, *args, **kwargs):
            r = super().request(*args, **kwargs)
            Counting.requests.append(r)
            return r

    pipe = Counting.from_checkpoint(make_tiny_checkpoint(tmp_path, window=48), device="cpu", threads=1)
    n = 40
    rng = np.random.default_rng(0)
    base = rest_pose(pipe.skeleton)[None].repeat(n, 0)
    item = EvalItem(name="d", positions=(base + rng.normal(0, 0.01, base.shape)).astype(np.float32), fps=30.0,
                    beats=np.arange(0, n / 30, 0.5), mel=rng.normal(-40, 10, (42, 80)).astype(np.float32), song="s")
    settings = EvalSettings(sampling=RequestSettings(steps=2, sampler=N.DDIM, eta=0.5, plant_feet=False), mm_samples=2,
                            mm_inputs=0, inbetween_spacings=(15,), forecast_seed=10, device="cpu", min_frames=8,
                            threads=1, attention=False)
    evaluate_checkpoint(split=[item, dataclasses.replace(item, name="e")], settings=settings, pipeline=pipe)
    # per item: the dance, the shuffled music, one in-betweening, one forecast
    assert len(Counting.requests) == 8
    assert all((r.settings.sampler, r.settings.steps, r.settings.eta, r.plant_feet) == (N.DDIM, 2, 0.5, None)
               for r in Counting.requests)
    assert {r.settings.seed for r in Counting.requests} == {0, 1}
    assert sum(r.constraint is not None for r in Counting.requests) == 4
