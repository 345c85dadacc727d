"""Optuna samplers by name (yawtune.tuning.samplers)."""

from __future__ import annotations

import pytest


def test_the_gp_sampler_hint_names_the_extra(monkeypatch):
    """Without PyTorch, --sampler gp says how to get it: the project's [gp] extra."""
    import builtins

    from yawtune.errors import YawtuneError
    from yawtune.tuning import make_sampler

    real_import = builtins.__import__

    def no_torch(name, *args, **kw):
        if name == "torch" or name.startswith("torch."):
            raise ImportError("No module named 'torch'")
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_torch)
    with pytest.raises(YawtuneError) as err:
        make_sampler("gp", 1)
    assert "pip install 'yawtune[gp]'" in str(err.value) and "pip install torch" not in str(err.value)


def test_the_cmaes_sampler_hint_names_the_extra(monkeypatch):
    """cmaes is an extra, not a core dependency: without it, --sampler cmaes names the extra."""
    import sys

    from yawtune.errors import YawtuneError
    from yawtune.tuning import make_sampler

    monkeypatch.setitem(sys.modules, "cmaes", None)  # import cmaes raises ImportError
    with pytest.raises(YawtuneError) as err:
        make_sampler("cmaes", 1)
    assert str(err.value) == ("sampler cmaes needs the cmaes package, which is not installed; install yawtune's "
                              "cmaes extra: pip install 'yawtune[cmaes]'")


def test_the_tpe_sampler_computes_its_tails_vectorised():
    """The TPE's log normal CDF is scipy's vectorised one (the scalar one made the sampler's
    cost grow with the square of the trials), and it gives Optuna's numbers."""
    import numpy as np
    from optuna.samplers._tpe import _truncnorm

    from yawtune.tuning import make_sampler

    make_sampler("tpe", 1)
    assert getattr(_truncnorm._log_ndtr, "_yawtune", False)
    x = np.array([-50.0, -20.5, -3.0, 0.0, 2.0, 7.0])
    expected = [-1254.8313611, -214.0667290, -6.6077262, -0.6931472, -0.0230129, -1.279813e-12]
    assert np.allclose(_truncnorm._log_ndtr(x), expected, rtol=1e-7)


def _fits_and_proposals(monkeypatch, batch):
    """A 40-trial study asked 4 trials at a time by make_sampler("tpe", batch=...), all 4
    suggested before they are told (as the trial loop does): how many times the TPE model
    was fitted (the candidates of each fit), and the proposals."""
    import math

    import optuna

    from yawtune.tuning import make_sampler, parse_space

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    fits = []
    real = optuna.samplers.TPESampler._compute_acquisition_func

    def counting(self, samples, below, above):
        fits.append(next(iter(samples.values())).size)
        return real(self, samples, below, above)

    monkeypatch.setattr(optuna.samplers.TPESampler, "_compute_acquisition_func", counting)
    space = parse_space()
    study = optuna.create_study(sampler=make_sampler("tpe", 7, batch=batch))
    proposals = []
    while len(study.trials) < 40:
        trials = [study.ask() for _ in range(4)]
        batch_params = [{r.name: r.suggest(tr) for r in space.ranges} for tr in trials]  # as run_batched does
        for tr, p in zip(trials, batch_params, strict=True):
            proposals.append(p)
            study.tell(tr, math.log(p["th_gyro"] / 1.5) ** 2 + math.log(p["mean_size"] / 70) ** 2)
    return fits, proposals


def test_the_tpe_sampler_suggests_a_batch_from_one_fit(monkeypatch):
    """With batch 4 the 28 trials after the first 12 (random: fewer than the 10 start-up
    trials had finished when they were suggested) come from 7 fits, one per batch of 4
    asked together (4 × 24 candidates each), not 28; the 4 of a batch differ."""
    fits, proposals = _fits_and_proposals(monkeypatch, 4)
    assert fits == [4 * 24] * 7
    for a in range(12, 40, 4):
        assert len({tuple(sorted(p.items())) for p in proposals[a:a + 4]}) == 4
    plain, _ = _fits_and_proposals(monkeypatch, 1)
    assert plain == [24] * 28
