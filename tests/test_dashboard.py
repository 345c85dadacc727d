"""optuna-dashboard (the extra ``yawtune[dashboard]``) shows a study that ``yawtune optimise``
wrote as ``yawtune study show`` does: the batched runner writes trials through Optuna's
private tables, and this keeps the README's ``optuna-dashboard sqlite:///reports/yawtune.db``
true. The dashboard's WSGI app is called in-process, as its HTTP server would call it."""

from __future__ import annotations

import json
from wsgiref.util import setup_testing_defaults

import pytest

optuna_dashboard = pytest.importorskip(
    "optuna_dashboard", reason="optuna-dashboard is not installed (pip install 'yawtune[dashboard]'; "
                               "the test extra includes it)")

SMALL = ["--suite", "thesis", "--scenario", "static", "--scenario", "rotations", "--duration", "20"]


def _get(app, path: str, query: str = "") -> dict:
    """GET ``path`` from the WSGI ``app``; its JSON body."""
    environ: dict = {}
    setup_testing_defaults(environ)
    environ.update(PATH_INFO=path, QUERY_STRING=query)
    status = []
    body = b"".join(app(environ, lambda s, headers, exc_info=None: status.append(s)))
    assert status == ["200 OK"], (path, status, body[:200])
    return json.loads(body)


def _external(param: dict) -> float:
    """A parameter's value as the dashboard gives it (a string), as a number."""
    return json.loads(param["param_external_value"])


def test_dashboard_shows_the_study_that_optimise_wrote(run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run("optimise", *SMALL, "--trials", "12", "--seed", "2", "--storage", "s.db",
                         "--study", "live", "--workers", "2")
    assert code == 0, err
    code, out, err = run("study", "show", "live", "--storage", "s.db", "--json")
    assert code == 0, err
    shown = json.loads(out)

    app = optuna_dashboard.wsgi(f"sqlite:///{tmp_path / 's.db'}")
    studies = _get(app, "/api/studies")["study_summaries"]
    assert [s["study_name"] for s in studies] == ["live"]
    assert studies[0]["directions"] == shown["directions"] == ["minimize"]
    study = _get(app, f"/api/studies/{studies[0]['study_id']}", "after=0")

    trials = {t["number"]: t for t in study["trials"]}
    complete = [t for t in trials.values() if t["state"] == "Complete"]
    assert len(trials) == sum(shown["counts"].values()) == 12
    assert len(complete) == shown["counts"]["complete"]
    for listed in shown["top"]:  # every parameter of the trials `study show` lists, to the last digit
        params = {p["name"]: _external(p) for p in trials[listed["trial"]]["params"]}
        assert params == listed["params"]
        assert trials[listed["trial"]]["values"] == listed["values"]
    (best,) = study["best_trials"]
    assert best["number"] == shown["best"]["trial"]
    assert best["values"] == shown["best"]["values"]
    assert {p["name"]: _external(p) for p in best["params"]} == shown["best"]["params"]
