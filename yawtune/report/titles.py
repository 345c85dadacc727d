"""The reproduced thesis figures' page titles, by figure number ("8" … "45/46").

Apart from the figures package, which loads matplotlib, so that the report's page plan
(:mod:`yawtune.report.pages`) is known before the first figure is drawn: the report
imports matplotlib and its page builders beside the emulation's workers, not before them."""

from __future__ import annotations

TITLES = {
    "8": "Abb. 8 — unfiltered yaw angle at rest",
    "12/13": "Abb. 12/13 — magnetometer noise, brushless motors switched on",
    "15/16": "Abb. 15/16 — Pololu DCM at rest, without and with magnetic disturbances",
    "17/18": "Abb. 17/18 — analogues of Otto 2012 with reject: rotations, and at rest with disturbances",
    "30": "Abb. 30 — noise of the magnetic angle with mean filters [MW-F] of 1, 50, 100 samples",
    "31": "Abb. 31 — no rotation, no disturbance",
    "32": "Abb. 32 — no rotation, no disturbance, strong gyro drift",
    "33": "Abb. 33 — no rotation, with magnetic disturbances",
    "34": "Abb. 34 — with rotations, no disturbance",
    "35": "Abb. 35 — with rotations, with magnetic disturbances",
    "37": "Abb. 37 — no rotation, control by the unfiltered yaw, Modi = filter status",
    "38": "Abb. 38 — no rotation, control by the filtered yaw",
    "39": "Abb. 39 — no rotation, filtered control, pliers and magnet, Modi = filter status",
    "40": "Abb. 40 — turned from outside, control by the filtered yaw",
    "41/42": "Abb. 41/42 — turned by hand, calibration of §5.2 (top) and current calibration (bottom)",
    "44": "Abb. 44 — flight quadrocopter at rest, motors off",
    "45/46": "Abb. 45/46 — free flight with filtered control, then standing without motors",
}
