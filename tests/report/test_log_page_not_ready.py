"""``report --logs``: a set not ready for more than half of a log is warned about, as replay does."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.mark.slow  # a matplotlib page: several seconds
def test_a_log_page_warns_for_a_set_not_ready_for_most_of_the_log():
    from yawtune.report.pages.logs import log_page

    warnings: list[str] = []
    fig = log_page(DATA / "small_de.csv", warnings)
    # small_de.csv: concept1[tab4] is not ready for 95.2 % of it (replay warns the same, tests/golden)
    assert any("concept1[tab4] not ready for 95.2 % of the log" in w for w in warnings), warnings
    caption = " ".join(t.get_text() for t in fig.texts)
    assert "concept1[tab4]" in caption and "not ready for 95 % of the log" in " ".join(caption.split())
