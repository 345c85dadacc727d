"""The thesis kernel's layout: variant codes, failed-criterion codes, the slots of the two
state arrays and of the variants' option array, and the outputs' names. One place, so the
kernels (:mod:`._sensor`, :mod:`._core`) and the Python face (:mod:`yawtune.filters.thesis`)
agree on every index."""

from __future__ import annotations

from typing import TypedDict

import numpy as np

VARIANT_THESIS = 0
VARIANT_REJECT = 1
VARIANT_CONCEPT1 = 2
VARIANTS = {"thesis": VARIANT_THESIS, "reject": VARIANT_REJECT, "concept1": VARIANT_CONCEPT1}

# failed-criterion codes in the per-sample output
FAILED_NONE = 0  # passed, or not tested (not ready)
FAILED_GYRO = 1  # criterion 1: |ΣΔΨ_gyro| ≥ th_gyro (a fast turn)
FAILED_NORM = 2  # criterion 2: Σ|ΔB| ≥ th_norm (a strong field)
FAILED_DIFF = 3  # criterion 3: |ΔΨ_mag − ΣΔΨ_gyro| ≥ th_diff (a ferromagnetic body)
FAILED_REF = 4   # reference criterion (variant): |B| or dip off its learned reference

# Stage-1 state slots
_S1_STARTED, _S1_T, _S1_B, _S1_PSI_RAW, _S1_PSI_UNWRAPPED = range(5)
_S1_SIZE = 5
# Stage-2 state slots
(_COUNTDOWN, _ENTERED, _POS, _COUNT, _SUM, _PSI, _SUM_DPSI, _SUM_DB, _PSI_MAG_PREV, _OFFSET,
 _TRUST, _ALPHA, _FIRST_DONE, _PASSED, _FAILED, _YAW_GYRO, _STARTED,
 # the variants of design §10 (all stay 0 with every variant off)
 _GYRO_SUM, _BIAS, _NORM_PREV, _SUM_NORM, _SUM_VERT, _REF_SET, _REF_NORM, _REF_DIP, _REF_FAILS,
 _GUARD_TRIPS,
 # the time-constant blend: the heading held at the last period (hold),
 # whether the guard bounded a sample's pull in the current period
 _PSI_HELD, _GUARD_HIT) = range(29)
_S2_SIZE = 29

# Options of the variants (design §10), one float64 array per parameter set: see
# :func:`variant_options`. Switches are 0/1.
(OPT_BIAS, OPT_BIAS_GAIN, OPT_BIAS_MAX, OPT_LAG, OPT_GUARD, OPT_GUARD_RATE, OPT_REF, OPT_TH_REF_NORM,
 OPT_TH_REF_DIP, OPT_REF_GAIN, OPT_REF_TIMEOUT, OPT_MEAN_RESET, OPT_TRUST_MAG, OPT_SUM_SIGNED,
 # the time-constant blend: its switch, dt/τ (the log's sample time over tau_mag: set per
 # log), the gate switch, and τ itself s (the batch evaluator sets dt/τ per log from it)
 OPT_BLEND_TC, OPT_DT_TAU, OPT_GATE, OPT_TAU_MAG) = range(18)
N_OPTS = 18

OUTPUT_NAMES = ("yaw", "yaw_gyro", "mag_angle", "offset", "alpha", "trust", "ready", "passed", "failed")


class FilterOutputs(TypedDict):
    """What :func:`filter_steps` returns (and ``run_filter`` for every filter): (n,) arrays."""

    yaw: np.ndarray        # deg, continuous (not wrapped): the corrected heading Ψ
    yaw_gyro: np.ndarray   # deg, gyro integration only
    mag_angle: np.ndarray  # deg, Ψ_mag, mean-filtered magnetic heading
    offset: np.ndarray     # deg, Ψ − Ψ_mag carried between passed tests
    alpha: np.ndarray      # –, gyro weight of the latest correction
    trust: np.ndarray      # 0..1
    ready: np.ndarray      # bool, status when the sample arrived
    passed: np.ndarray     # bool, latest test passed
    failed: np.ndarray     # int8, criterion 1/2/3 of the latest failed test, 0 = none
