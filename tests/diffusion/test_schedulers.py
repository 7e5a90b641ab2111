import numpy as np
import pytest
import torch
from diffusion_fakes import GaussianDenoiser

from core.diffusion import NoiseSchedule, make_scheduler, scheduler_step
from core.names import SCHEDULERS


def _run(name, schedule, model, x, steps, eta=0.0, generator=None):
    sched = make_scheduler(name, schedule, steps, eta)
    for t in sched.timesteps:
        tb = torch.full((x.shape[0],), int(t))
        x = scheduler_step(sched, model(x, tb), t, x, eta, generator)
    return x, sched


def _exact_ode(x_t, t, schedule, mu, var):
    """The probability-flow ODE from x_t to t = 0 for Gaussian data: the monotone (affine) transport map."""
    a = schedule.alphas_cumprod[t].item()
    return mu + var ** 0.5 * (x_t - a ** 0.5 * mu) / (a * var + 1 - a) ** 0.5


@pytest.mark.parametrize("name", SCHEDULERS)
@pytest.mark.parametrize("beta_schedule", ["linear", "cosine"])
def test_alphas_cumprod_match_training(name, beta_schedule):
    s = NoiseSchedule(beta_schedule=beta_schedule)
    sched = make_scheduler(name, s, 10)
    np.testing.assert_allclose(sched.alphas_cumprod.double().numpy(), s.alphas_cumprod.numpy(), rtol=2e-5, atol=1e-7)
    if name != "dpmpp":       # ours predicts from eps by construction; diffusers' are told so
        assert sched.config.prediction_type == "epsilon"
    assert int(sched.timesteps[0]) == s.T - 1


def _diffusers_dpmpp(schedule, steps):
    from diffusers import DPMSolverMultistepScheduler
    d = DPMSolverMultistepScheduler(num_train_timesteps=schedule.T, trained_betas=schedule.betas.numpy().copy(),
                                    prediction_type="epsilon", algorithm_type="dpmsolver++", solver_order=2,
                                    thresholding=False)
    d.set_timesteps(steps)
    return d


@pytest.mark.parametrize("beta_schedule", ["linear", "cosine"])
@pytest.mark.parametrize("steps,begin", [(1, 0), (2, 0), (2, 1), (3, 0), (10, 0), (10, 5), (20, 0), (20, 13)])
def test_our_dpm_solver_is_diffusers_bit_for_bit(beta_schedule, steps, begin):
    """The default solver is written out (no diffusers import at start-up); it must stay diffusers' to the bit,
    from the start and from a warm-start index, through the first-order first and last steps."""
    from core.diffusion.schedulers import DPMSolverPP
    s = NoiseSchedule(beta_schedule=beta_schedule)
    theirs, ours = _diffusers_dpmpp(s, steps), DPMSolverPP(s, spacing="linspace")
    ours.set_timesteps(steps)
    torch.testing.assert_close(ours.timesteps, theirs.timesteps, rtol=0, atol=0)
    torch.testing.assert_close(ours.sigmas, theirs.sigmas, rtol=0, atol=0)
    theirs.set_begin_index(begin)
    ours.set_begin_index(begin)
    g = torch.Generator().manual_seed(steps + begin)
    x = torch.randn(2, 5, 7, generator=g) * 30
    a = b = x
    for t in ours.timesteps[begin:]:
        eps = torch.tanh(a / 10) + 0.1 * torch.randn(a.shape, generator=g)    # depends on the path taken
        a = theirs.step(eps, t, a).prev_sample
        b = scheduler_step(ours, eps, t, b)
        assert torch.equal(a, b), f"step at t={int(t)} differs by {(a - b).abs().max().item()}"


@pytest.mark.parametrize("beta_schedule", ["linear", "cosine"])
@pytest.mark.parametrize("steps", [1, 2, 10, 14, 50, 400, 1000])
def test_the_default_spacing_is_uniform_in_log_snr_from_t_max_down_to_the_clean_end(beta_schedule, steps):
    """DPM-Solver++'s steps (the same update as diffusers', tested above with diffusers' spacing) sit at equal
    distances in log-sigma from t = T-1 down to near t = 0, where linspace stops at t = T / steps."""
    s = NoiseSchedule(beta_schedule=beta_schedule)
    sched = make_scheduler("dpmpp", s, steps)
    ts = sched.timesteps.numpy()
    assert len(ts) == steps and ts[0] == s.T - 1 and np.all(np.diff(ts) < 0)
    log_sig = 0.5 * np.log((1 - s.alphas_cumprod.numpy()) / s.alphas_cumprod.numpy())
    if steps == s.T:
        assert np.array_equal(ts, np.arange(s.T)[::-1])     # every training step once
    if steps > 50:       # the clean end's steps are pushed apart to stay distinct: not uniform there
        return
    gaps = -np.diff(log_sig[ts])[1:]               # the first step stays at T-1 (a capped range for cosine)
    want = (min(log_sig[-1], 5.1) - log_sig[0]) / steps
    # each step at the training step nearest its log-sigma: gaps equal up to one training step's rounding
    assert np.all(np.abs(gaps - want) < 0.1 * want + 2 * np.abs(np.diff(log_sig)).max())
    if steps >= 10:
        assert ts[-1] <= 5            # linspace: T / steps, 20 at 50 steps
    # the solver integrates along these steps' own sigmas, ending at sigma 0
    np.testing.assert_allclose(sched.sigmas[:-1].numpy(), np.exp(log_sig[ts]), rtol=5e-4)    # float32 abar
    assert float(sched.sigmas[-1]) == 0.0


def test_the_default_sampler_does_not_import_diffusers(tmp_path):
    """diffusers costs seconds at start-up; only the samplers that are diffusers' may import it."""
    import subprocess
    import sys
    code = ("import sys; from core.pipeline import Pipeline; from core.testing import make_tiny_checkpoint; "
            f"p = Pipeline.from_checkpoint(make_tiny_checkpoint({str(tmp_path / 'c')!r}), device='cpu'); "
            "p.sample(p.request(16, steps=3)); print('diffusers' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**__import__("os").environ, "MOFUSION_THREADS": "1"})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_ddpm_defaults_to_all_steps_and_unknown_name(schedule):
    assert len(make_scheduler("ddpm", schedule).timesteps) == schedule.T
    with pytest.raises(ValueError, match=", ".join(SCHEDULERS)):
        make_scheduler("euler", schedule, 10)
    with pytest.raises(ValueError, match="steps"):
        make_scheduler("ddim", schedule, 0)


@pytest.mark.parametrize("name", SCHEDULERS)
def test_pred_original_sample_is_eq5(name, schedule):
    g = torch.Generator().manual_seed(1)
    x = torch.randn(2, 3, 8, generator=g)
    eps = torch.randn(2, 3, 8, generator=g)
    sched = make_scheduler(name, schedule, 10)
    t = sched.timesteps[3]
    ours = schedule.predict_x0(x, torch.full((2,), int(t)), eps)
    if name in ("ddpm", "ddim"):
        theirs = sched.step(eps, t, x).pred_original_sample
    else:   # the multistep solvers convert the eps prediction to x0 first (data-prediction form)
        sched._step_index = 3
        theirs = sched.convert_model_output(eps, sample=x)
    torch.testing.assert_close(theirs, ours, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("steps", [1, 5, 50])
def test_ddim_is_exact_for_point_mass_data(schedule, steps):
    """Data = a point mass: eps is constant along the ODE, so DDIM (eta 0) is exact at any step count."""
    model = GaussianDenoiser(schedule, mu=[0.7, -1.3], var=[0.0, 0.0])
    x_t = torch.randn(4, 2, 5, generator=torch.Generator().manual_seed(2))
    out, _ = _run("ddim", schedule, model, x_t, steps)
    torch.testing.assert_close(out, model.mu.expand_as(out), atol=1e-4, rtol=0)


@pytest.mark.parametrize("name,steps,tol", [("ddim", 250, 2e-2), ("dpmpp", 50, 5e-3), ("unipc", 50, 5e-3)])
def test_ode_solvers_reach_the_exact_ode_answer(schedule, name, steps, tol):
    mu, var = 0.5, 0.3
    model = GaussianDenoiser(schedule, mu=[mu], var=[var])
    x_t = torch.randn(64, 1, 1, generator=torch.Generator().manual_seed(3))
    out, _ = _run(name, schedule, model, x_t, steps)
    exact = _exact_ode(x_t, schedule.T - 1, schedule, mu, var)
    err = (out - exact).abs().max().item()
    assert err < tol, f"{name}: max error {err:.4f} against the exact ODE map"
    # and the answer is not trivial: it depends on the start point
    assert out.std().item() > 0.3


@pytest.mark.parametrize("name,eta,steps", [("ddpm", 0.0, None), ("ddim", 1.0, 1000), ("dpmpp", 0.0, 50)])
def test_samples_follow_the_data_distribution(schedule, name, eta, steps):
    """Ancestral samplers plug in E[x0 | x_t] and lose Var(x0 | x_t) per step, so they need all T steps to be
    exact; the ODE solver is exact in distribution once converged."""
    mu, var = -0.4, 0.25
    model = GaussianDenoiser(schedule, mu=[mu], var=[var])
    g = torch.Generator().manual_seed(4)
    x = torch.randn(4000, 1, 1, generator=g)
    out, _ = _run(name, schedule, model, x, steps, eta, generator=g)
    assert out.mean().item() == pytest.approx(mu, abs=0.04)
    assert out.std().item() == pytest.approx(var ** 0.5, abs=0.04)


def test_ddpm_and_ddim_eta_are_stochastic_but_seeded(schedule):
    model = GaussianDenoiser(schedule, mu=[0.0], var=[1.0])
    x = torch.randn(8, 1, 4, generator=torch.Generator().manual_seed(0))
    a, _ = _run("ddim", schedule, model, x, 10, 1.0, torch.Generator().manual_seed(5))
    b, _ = _run("ddim", schedule, model, x, 10, 1.0, torch.Generator().manual_seed(5))
    c, _ = _run("ddim", schedule, model, x, 10, 1.0, torch.Generator().manual_seed(6))
    d, _ = _run("ddim", schedule, model, x, 10, 0.0, torch.Generator().manual_seed(6))
    torch.testing.assert_close(a, b)
    assert not torch.allclose(a, c) and not torch.allclose(c, d)
