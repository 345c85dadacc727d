"""Optimisation of the thesis filter's thresholds with Optuna (design §9).

The thesis hand-picked four threshold sets (Tab. 3–6). :func:`optimise` searches
``th_gyro``, ``th_norm``, ``th_diff`` and ``mean_size`` instead, over many logs at
once, and reports how the best set holds on logs the search never saw.

Pieces, in the order the data flows:

- :class:`SearchSpace` — what is searched (:data:`DEFAULT_RANGES`, widened, narrowed or
  fixed with ``--param name=lo:hi`` / ``name=value``) and what is held fixed.
- :class:`SuiteDefinition` / :data:`THESIS_SUITE` — the default suite: emulated thesis
  scenarios × training seeds, with held-out seeds (and optionally held-out scenarios).
  Its logs are emulated in memory once per process (:func:`emulated_log` is cached).
- :class:`TuningLog` — a log prepared once (sensor steps cached by
  :class:`~yawtune.replay.PreparedLog`) with the reference it is scored against.
- :class:`Evaluator` — the per-trial objective: only the cheap compiled
  ``correct_yaw`` stage runs per trial, and the heading error is reduced by one compiled
  pass (:func:`_score_pass`) that computes exactly what :func:`yawtune.scoring.score_heading`
  computes (the result table uses the library's ``score_run`` itself, so the two are
  compared on every run: the best trial's value is the table's train score).
- :func:`open_storage` — Optuna storage: SQLite file (default ``reports/yawtune.db``), any
  SQLAlchemy URL, or an Optuna journal file. Optuna's storage is the only coordination
  between worker processes and machines.
- :func:`optimise` — create or resume a study, run it with N worker processes, write the
  best parameters as TOML and return an :class:`OptimiseResult` (the CLI renders it;
  ``to_json()`` is what ``--json`` prints).

Modules, one per piece: ``space`` (search space), ``suite`` (emulated suite), ``logs``
(tuning logs, training sources), ``objective`` (the per-trial objective and canonical
scoring), ``storage`` (Optuna storages), ``samplers``, ``runner`` (trials in this process
or in worker processes), ``progress_bar``, ``results`` (the result table and TOML),
``study`` (:func:`optimise` itself) and ``studies`` (reading studies back). Everything
public is re-exported here; import from ``yawtune.tuning``.

Decisions (design §9 leaves them open; each is documented where it is made):

- ``--trials N`` is the number of *finished* trials the study should have. A run adds
  trials until the study has N (a rerun of the same command after Ctrl-C or ``kill -9``
  continues; raise N to extend a study). Each finished trial is committed to the storage
  by Optuna before the next starts, so an interruption loses at most the trials running
  at that moment. The workers of one run end with exactly N (they share a trial budget,
  ``runner.TrialBudget``); with other runs or machines on the study it may end up to
  (runners − 1) trials above N on a journal file: running trials are finished, never
  discarded.
- The objective is the plain mean over the training logs of the per-log score
  (``drift`` as ``|drift|``); every log weighs the same whatever its length. ``aggregate``
  (``--aggregate``) can make it the worst log's score or the mean of the worst half.
- ``cv`` (``--cv K``) cross-validates over K folds of whole logs first (``cv``:
  :func:`cross_validate`) and the set written is the recommended one: the tuned set, or the
  best preset where the tuned set does not beat it on held-out or cross-validated logs.
- ``lag`` is measured, not assumed: the least-squares time shift τ (s) of the heading
  behind the reference during turns, τ = −Σ e·ω / Σ ω² pooled over the training logs
  (e the scored heading error, ω the reference's yaw rate); the objective is |τ|.
- A new study starts with the four thesis presets as its first trials (enqueued), so it
  never ends worse than the best of them on its training logs.
- The thesis presets in the result table keep their thresholds and ``mean_size`` and
  take the study's fixed settings (``period``, ``tilt``, ``alpha_max`` …), so the table
  compares threshold sets and nothing else.
"""

from .._lazy import lazy_getattr

# the public names load on first use, each from its module: the objective and the runner load numba,
# pandas and optuna, which `yawtune --help` and `yawtune study list` do without
_PUBLIC = {
    "DEFAULT_RANGES": ".space", "UNITS": ".space", "VARIANT_RANGES": ".space", "Choice": ".space", "Range": ".space",
    "SearchSpace": ".space", "parse_space": ".space",
    "SPLIT_HELDOUT": ".suite", "SPLIT_HELDOUT_SCENARIOS": ".suite", "SPLIT_HELDOUT_SEEDS": ".suite",
    "SPLIT_TRAIN": ".suite", "SUITES": ".suite", "THESIS_SUITE": ".suite", "SuiteDefinition": ".suite",
    "emulated_log": ".suite", "get_suite": ".suite",
    "TrainingSet": ".logs", "TrainingSource": ".logs", "TuningLog": ".logs", "file_logs": ".logs",
    "suite_logs": ".logs", "training_set": ".logs", "tuning_log": ".logs",
    "OBJECTIVES": ".objective", "OBJECTIVE_UNITS": ".objective", "SECOND_OBJECTIVES": ".objective",
    "Evaluator": ".objective", "score_sets": ".objective", "check_objective_choice": ".objective",
    "resolve_objective": ".objective",
    "DEFAULT_STORAGE": ".storage", "close_storage": ".storage", "describe_storage": ".storage",
    "load_optuna": ".storage", "open_storage": ".storage", "storage_file": ".storage", "storage_kind": ".storage",
    "check_storage": ".storage",
    "SAMPLERS": ".samplers", "TPE_STARTUP_TRIALS": ".samplers", "make_sampler": ".samplers",
    "OptimiseSetup": ".runner",
    "BestTrial": ".records", "HeldoutGain": ".records", "OptimiseResult": ".records", "ResultRow": ".records",
    "StudyDetail": ".records", "StudySummary": ".records", "TrialCounts": ".records", "TrialView": ".records",
    "best_trial": ".results", "finite": ".results", "importances": ".results", "preset_sets": ".results",
    "preset_starts": ".results", "write_params": ".results",
    "DEFAULT_OUT": ".study", "check_run": ".study", "default_study_name": ".study", "optimise": ".study",
    "check_study_name": ".study",
    "best_params": ".studies", "export_study": ".studies", "list_studies": ".studies", "read_study": ".studies",
    "show_study": ".studies", "opened_storage": ".storage", "recommended_preset": ".studies",
    "CrossValidation": ".records", "ConfigurationScores": ".records", "FoldScores": ".records",
    "PresetScores": ".records", "Recommendation": ".records", "ScoreSpread": ".records", "Verdict": ".records",
    "AGGREGATES": ".objective", "assign_folds": ".cv", "cross_validate": ".cv",
}

__all__ = [
    "AGGREGATES",
    "ConfigurationScores",
    "CrossValidation",
    "FoldScores",
    "PresetScores",
    "Recommendation",
    "ScoreSpread",
    "Verdict",
    "assign_folds",
    "cross_validate",
    "recommended_preset",
    "BestTrial",
    "DEFAULT_OUT",
    "DEFAULT_RANGES",
    "VARIANT_RANGES",
    "Choice",
    "DEFAULT_STORAGE",
    "Evaluator",
    "HeldoutGain",
    "OBJECTIVES",
    "OBJECTIVE_UNITS",
    "OptimiseResult",
    "OptimiseSetup",
    "Range",
    "ResultRow",
    "SAMPLERS",
    "SECOND_OBJECTIVES",
    "SPLIT_HELDOUT",
    "SPLIT_HELDOUT_SCENARIOS",
    "SPLIT_HELDOUT_SEEDS",
    "SPLIT_TRAIN",
    "SUITES",
    "SearchSpace",
    "StudyDetail",
    "StudySummary",
    "SuiteDefinition",
    "THESIS_SUITE",
    "TPE_STARTUP_TRIALS",
    "TrainingSet",
    "TrainingSource",
    "TrialCounts",
    "TrialView",
    "TuningLog",
    "UNITS",
    "best_params",
    "best_trial",
    "close_storage",
    "default_study_name",
    "describe_storage",
    "emulated_log",
    "load_optuna",
    "export_study",
    "file_logs",
    "finite",
    "get_suite",
    "importances",
    "list_studies",
    "make_sampler",
    "open_storage",
    "opened_storage",
    "read_study",
    "storage_file",
    "optimise",
    "parse_space",
    "preset_sets",
    "preset_starts",
    "check_objective_choice",
    "check_storage",
    "check_study_name",
    "resolve_objective",
    "score_sets",
    "show_study",
    "storage_kind",
    "suite_logs",
    "training_set",
    "tuning_log",
    "write_params",
]


__getattr__ = lazy_getattr(__name__, _PUBLIC, globals())
