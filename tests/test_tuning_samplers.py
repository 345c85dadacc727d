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
