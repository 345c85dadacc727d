"""The optimisation page's axes say what the study minimised and in which unit."""

import pytest

from yawtune.filters.params import FilterParams
from yawtune.report.evaluation import OptimisedSet
from yawtune.report.pages.optimisation import optimisation_page


def _labels(fig) -> list[tuple[str, str]]:
    return [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes if ax.get_xlabel() or ax.get_ylabel()]


@pytest.mark.parametrize("objective, says", [
    ("drift", "objective: |drift| (error at the end − at the start) [deg]"),
    ("rmse_abs", "objective: rmse_abs vs truth (absolute) [deg]"),
    ("rmse", "objective: rmse vs truth (relative to its start) [deg]"),
])
def test_the_history_axis_names_the_objective(objective, says):
    import matplotlib.pyplot as plt

    opt = OptimisedSet(FilterParams(name="optimised"), "a study", history=[(0, 2.0), (1, 1.5)],
                       importances="none", objective=objective, train_value=1.5)
    fig = optimisation_page(opt, None)
    assert ("trial number", says) in _labels(fig)
    plt.close(fig)


def test_the_pareto_axes_have_their_objectives_and_units():
    import matplotlib.pyplot as plt

    opt = OptimisedSet(FilterParams(name="optimised"), "a study", history=[(0, 2.0), (1, 1.5)],
                       pareto=[(1.5, 0.2), (2.0, 0.1)], importances="none", objective="drift",
                       second_objective="not_ready", train_value=1.5)
    fig = optimisation_page(opt, None)
    assert ("|drift| (error at the end − at the start) [deg]", "not ready (share of the samples) [fraction]") \
        in _labels(fig)
    plt.close(fig)
