"""The title page."""

from __future__ import annotations

import datetime as _dt

from ... import __version__
from ...filters.params import FilterParams
from .. import figures as F
from ..evaluation import PRESETS, OptimisedSet, peer_filters
from . import TITLE

def title_page(seeds, opt: OptimisedSet, broad_note: str, quick: bool, logs):
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    p = opt.params
    lines = [
        f"yawtune {__version__} — {now}{' — QUICK run (fewer seeds, shorter study)' if quick else ''}",
        "",
        "Thesis: M. Bethge (2014), Optimierung einer magnetischen Orientierungskompensation durch "
        "Magnetfeldfehlererkennung (AQopter18).",
        f"Seeds: {', '.join(map(str, seeds))} (every emulated number is the mean ± sd over these, n = {len(seeds)}).",
        "Parameter sets (th_gyro deg/period, th_norm G/period, th_diff deg/period, mean_size samples):",
    ]
    for name in PRESETS:
        q = FilterParams.preset(name)
        lines.append(f"   {name}: {q.th_gyro:g}, {q.th_norm:g}, {q.th_diff:g}, {q.mean_size}")
    lines.append(f"   optimised: {p.th_gyro:.4g}, {p.th_norm:.4g}, {p.th_diff:.4g}, {p.mean_size}")
    lines += [
        f"   optimised set from: {opt.source}.",
        "",
        "Where each number comes from:",
        "   emulated scenarios (yawtune's hardware emulator, SPEC §8) replayed with yawtune's filters; scores against",
        "   the emulator's truth (SPEC §7); the thesis's numbers are quoted from its text (§2.4–§5.4).",
        "   Filters: gyro, concept1, reject, dcm (Pololu MinIMU-9 AHRS), thesis (Konzept II) "
        f"with Tab. 3–6; peers: {', '.join(peer_filters()) or 'none registered'}.",
        "   Abb. 17/18 are analogues (Otto 2012's measurements re-enacted with 'reject'), not reproductions.",
        f"BROAD section: {broad_note}",
        f"User logs: {', '.join(str(x) for x in logs) if logs else 'none given (--logs LOG … adds a page each)'}.",
    ]
    return F.text_page(TITLE, lines)
