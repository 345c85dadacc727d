"""A mapping file written from what the reader recognised (``yawtune columns FILE
--write-mapping map.toml``): every column it read, by position, and every column it did
not, as a comment to fill in. Read back, the template gives the same reading."""

from __future__ import annotations

import json

from ...log import COLUMNS
from .plan import ReadPlan


def _toml_string(text: str) -> str:
    return json.dumps(text, ensure_ascii=False)  # a JSON string is a TOML basic string


def mapping_template(plan: ReadPlan) -> str:
    """The TOML text of a mapping that reads ``plan``'s file as the plan does."""
    delim = {"\t": "\\t"}.get(plan.delimiter, plan.delimiter)
    out = [f"# yawtune column mapping for {plan.path.name} (the format: docs/logs.md)",
           "# Columns are named by position (#N: the N-th column, 1-based), whatever the header says.",
           "", "[options]", f'delimiter = "{delim}"', f'decimal = "{plan.decimal}"',
           f"header_lines = {len(plan.header_lines)}"]
    if plan.rate is not None:
        out.append(f"rate = {plan.rate!r}")
    if plan.time == "strict":
        out.append('time = "strict"')
    out += ["", "[columns]"]
    canonical = [c for c in plan.columns if c.canonical and c.how not in ("framing", "ignored", "extra")]
    width = max((len(f'"#{c.index + 1}"') for c in plan.columns), default=4)
    for c in plan.columns:
        key = f'"#{c.index + 1}"'.ljust(width)
        note = f"  # {c.source}" if c.source and c.source != f"#{c.index + 1}" else ""
        if c.how == "assumed unit":
            note = (note or "  #") + " (the unit was assumed: check it)"
        if c.how == "framing":
            out.append(f'{key} = "ignore"{note} (framing)')
        elif c.how == "ignored":
            out.append(f'{key} = "ignore"{note}')
        elif c.duplicate:
            out.append(f'{key} = "ignore"{note} ({c.how}: map this one instead if it is the one)')
        elif c in canonical:
            if c.how == "mapping (scale)":
                spec = f"{{ name = {_toml_string(c.name)}, scale = {c.scale!r} }}"
            else:
                spec = f"{{ name = {_toml_string(c.name)}, unit = {_toml_string(c.unit)} }}"
            out.append(f"{key} = {spec}{note}")
        else:
            shown = f" ({c.source})" if note else ""
            out.append(f'# {key} = {{ name = "?", unit = "?" }}  # not read{shown}: name it '
                       f'(a yawtune column) or "ignore"')
    out += ["", "# yawtune columns: " + ", ".join(COLUMNS), ""]
    return "\n".join(out)
