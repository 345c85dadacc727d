"""The one exception type that reaches a user as a one-line message.

Library code raises :class:`YawtuneError` for every problem with the user's input
(files, options, parameters). The CLI prints ``yawtune: error: <message>`` and exits
with status 2; anything else that escapes is a bug and keeps its traceback.
"""

from contextlib import contextmanager
from pathlib import Path


class YawtuneError(Exception):
    """Bad input: a file, an option or a parameter. The message is shown as is."""


@contextmanager
def reading(path, what: str):
    """Turn the ways of failing to open a file the user named (a ``what`` file: "log",
    "parameter", "mapping", "calibration") into one-line YawtuneErrors."""
    try:
        yield
    except FileNotFoundError:
        raise YawtuneError(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise YawtuneError(f"{path}: is a directory, not a {what} file") from None
    except PermissionError:
        raise YawtuneError(f"{path}: cannot read the {what} file (permission denied)") from None


def read_toml(path, what: str) -> dict:
    """Parse a TOML file that the user named, as a ``what`` file; every way it can fail
    is a one-line YawtuneError."""
    import tomllib

    try:
        with reading(path, what):
            text = Path(path).read_text(encoding="utf-8")
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise YawtuneError(f"{path}: the {what} file does not parse as TOML ({exc})") from None
