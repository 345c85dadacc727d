"""The title page."""

from __future__ import annotations

import datetime as _dt

from ... import __version__
from ...filters.params import PARAMETERS, FilterParams
from .. import figures as F
from ..evaluation import PRESETS, THESIS_TUNED, OptimisedSet, peer_filters
from . import TITLE
from .cells import parameter_cell

def title_page(seeds, opt: OptimisedSet, broad_note: str, quick: bool, logs):
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    p = opt.params
    lines = [
        f"yawtune {__version__} — {now}{' — QUICK run (fewer seeds, shorter study)' if quick else ''}",
        "",
        "Thesis: M. Bethge (2014), Optimierung einer magnetischen Orientierungskompensation durch "
        "Magnetfeldfehlererkennung (AQopter18).",
        f"Seeds: {', '.join(map(str, seeds))} (every emulated number is the mean ± sd over these, n = {len(seeds)}).",
        f"Parameter sets ({', '.join(f'{k} {PARAMETERS[k].unit}' for k in THESIS_TUNED)}):",
    ]
    for name in PRESETS:
        q = FilterParams.preset(name)
        lines.append(f"   {name}: {', '.join(f'{getattr(q, k):g}' for k in THESIS_TUNED)}")
    lines.append(f"   optimised: {', '.join(parameter_cell(k, getattr(p, k), 4) for k in THESIS_TUNED)}")
    lines += [
        f"   optimised set from: {opt.source}.",
        "",
        "Where each number comes from:",
        ("   emulated scenarios (yawtune's hardware emulator, design §8) replayed with yawtune's filters; "
         "scores against"),
        "   the emulator's truth (design §7); the thesis's numbers are quoted from its text (§2.4–§5.4).",
        "   Filters: gyro, concept1, reject, dcm (Pololu MinIMU-9 AHRS), thesis (Konzept II) "
        f"with Tab. 3–6; peers: {', '.join(peer_filters()) or 'none registered'}.",
        "   Abb. 17/18 are analogues (Otto 2012's measurements re-enacted with 'reject'), not reproductions.",
        f"BROAD section: {broad_note}",
        f"User logs: {', '.join(str(x) for x in logs) if logs else 'none given (--logs LOG … adds a page each)'}.",
    ]
    return F.text_page(TITLE, lines)
