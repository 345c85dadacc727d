"""Optuna samplers by name."""

from __future__ import annotations


from ..errors import YawtuneError


SAMPLERS = ("tpe", "gp", "cmaes", "random")
TPE_STARTUP_TRIALS = 10
#: The largest seed a sampler takes: numpy's RandomState, under every Optuna sampler, holds 32 bits.
MAX_SEED = 2**32 - 1


def check_seed(seed, *, workers: int = 1, param: str = "seed") -> int | None:
    """Refuse, before any work, a sampler seed that is not an integer in 0 … 2³²−1, counting
    the seeds ``seed + i`` of ``workers`` worker processes (a worker's seed beyond the bound
    would fail only when it starts, after the others have run)."""
    import numbers

    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise YawtuneError("the seed must be a non-negative integer", param=param, value=repr(seed))
    top = MAX_SEED - (workers - 1)
    if seed > top:
        each = f" (worker i uses seed + i: with {workers} workers at most {top})" if workers > 1 else ""
        raise YawtuneError(f"the seed must be at most 2**32 - 1 = {MAX_SEED}{each}", param=param, value=seed)
    return int(seed)


def make_sampler(name: str, seed: int | None, n_objectives: int = 1, batch: int = 1):
    """An Optuna sampler by name. ``tpe``: multivariate TPE (faster per trial than the
    independent one and better on these coupled thresholds), 10 random start-up trials,
    constant liar (workers avoid each other's running trials); with ``batch`` > 1 the
    trials asked together are suggested from one fit of its model (the trial loop's batch,
    :func:`._optuna_rdb.batch_tpe_sampler`). ``gp`` needs PyTorch, ``cmaes`` the ``cmaes``
    package and one objective."""
    import optuna

    if name == "tpe":
        from ._optuna_rdb import batch_tpe_sampler, vectorised_tpe_tails

        vectorised_tpe_tails()
        return batch_tpe_sampler(batch, seed=seed, multivariate=True, constant_liar=True,
                                 n_startup_trials=TPE_STARTUP_TRIALS)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "gp":
        try:
            import torch  # noqa: F401
        except ImportError:
            raise YawtuneError("{sampler} gp needs PyTorch, which is not installed; install yawtune's gp extra: "
                               "pip install 'yawtune[gp]'", param="sampler") from None
        return optuna.samplers.GPSampler(seed=seed)
    if name == "cmaes":
        if n_objectives > 1:
            raise YawtuneError("{sampler} cmaes optimises one objective; use tpe or random with {second}",
                               param="sampler", also=("second",))
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise YawtuneError("{sampler} cmaes needs the cmaes package, which is not installed; install "
                               "yawtune's cmaes extra: pip install 'yawtune[cmaes]'", param="sampler") from None
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    raise YawtuneError(f"choose {', '.join(SAMPLERS)}", param="sampler", value=repr(name))
