"""I8QuatPlay CSV exports: a tolerant, explicit reader and an exact writer.

The reader (design §2.1 **Decision**) sniffs the delimiter (``,`` ``;`` or tab) and the
decimal mark (point or comma, as German Windows exports write; a stray cell of the
other mark is read and counted), skips a preamble, flattens a header of several lines (a
group line over a component line, units beneath the names), spreads rounded repeated time
stamps, drops ``$``/``#`` framing fields, matches header names case-insensitively against English, German and
firmware aliases, honours units in headers (``gyro_z [dps]``, ``mag_x (uT)``), and
accepts a TOML mapping file for any other layout (docs/logs.md). It never modifies the file, and every
problem is a one-line :class:`~yawtune.errors.YawtuneError` naming the file and line.

The writer produces the same layout (firmware names with units in the header, ``;``
and decimal comma by default, ``dialect="en"`` for ``,`` and a point), with every float
written in its shortest exact form so that write → read round-trips bit for bit. A JSON
sidecar ``<name>.yawtune.json`` (formerly ``<name>.json``, still read) beside the CSV
carries calibration and firmware parameters.

aliases.py  header aliases, firmware names, header units
mapping.py  TOML mapping files (Mapping, load_mapping)
plan.py     sniffing and the column plan (ColumnPlan, ReadPlan, plan_read)
reader.py   read_i8quatplay: the fast regular path and the checked one, gap filling
_numbers.py the one-pass parser of a plain export's numbers (the fast path's first try)
sidecar.py  read_sidecar, check_log_output
template.py mapping_template: a mapping file of what the reader recognised
writer.py   write_i8quatplay, check_dialect
"""

from ...fileio import SIDECAR_SUFFIX, old_sidecar_path, sidecar_path, sidecar_paths
from .aliases import ALIASES, FIRMWARE_NAMES, HEADER_UNITS, normalise
from .mapping import Mapping, load_mapping
from .plan import NO_HEADER_HINT, ColumnPlan, ReadPlan, plan_read
from .reader import read_i8quatplay
from .sidecar import check_log_output, read_sidecar
from .writer import DIALECTS, check_dialect, header_name, write_i8quatplay

__all__ = ["ALIASES", "DIALECTS", "FIRMWARE_NAMES", "HEADER_UNITS", "NO_HEADER_HINT", "SIDECAR_SUFFIX", "ColumnPlan",
           "Mapping", "ReadPlan", "check_dialect", "check_log_output", "header_name", "load_mapping", "normalise",
           "old_sidecar_path", "plan_read", "read_i8quatplay", "read_sidecar", "sidecar_path", "sidecar_paths",
           "write_i8quatplay"]
