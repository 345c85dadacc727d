"""The one exception type that reaches a user as a one-line message.

Library code raises :class:`YawtuneError` for every problem with the user's input
(files, options, parameters). The CLI prints ``yawtune: error: <message>`` and exits
with status 2; anything else that escapes is a bug and keeps its traceback.
"""

from contextlib import contextmanager
from pathlib import Path


_NO_VALUE = object()


class YawtuneError(Exception):
    """Bad input: a file, an option or a parameter, as a one-line message.

    The library speaks Python's words; the CLI speaks its flags. So a message about a
    parameter names it by its *library* name and says which one it is:

    - ``YawtuneError("give at least 1", param="trials", value=0)`` reads
      ``trials = 0: give at least 1`` (``str(exc)``); the CLI shows it as
      ``--trials 0: give at least 1`` (:meth:`render` with the flag). ``value`` is shown
      with ``str()``: pass ``repr(x)`` where the value should appear quoted.
    - Without ``value``, ``{param}`` in the message marks where the parameter is named,
      and ``{NAME}`` for each name in ``also`` marks another parameter the message
      mentions: ``YawtuneError("{holdout} names every scenario", param="holdout")``.

    ``param`` (the library name) is kept on the exception for callers to inspect.
    """

    def __init__(self, message: str, *, param: str | None = None, value: object = _NO_VALUE,
                 also: tuple[str, ...] = ()):
        self.message = message
        self.param = param
        self.value = value
        self.also = tuple(also)
        super().__init__(self.render())

    @property
    def names(self) -> tuple[str, ...]:
        """Every parameter the message names: ``param`` first, then ``also``."""
        return ((self.param,) if self.param else ()) + self.also

    def render(self, flag_of=None) -> str:
        """The message, naming each parameter by ``flag_of(name)`` (the CLI passes its
        flag table) or, by default, by its library name."""
        def shown(name: str) -> str:
            return name if flag_of is None else flag_of(name)

        text = self.message
        for name in self.names:
            text = text.replace("{" + name + "}", shown(name))
        if self.param and self.value is not _NO_VALUE:
            lead = f"{self.param} = {self.value}" if flag_of is None else f"{shown(self.param)} {self.value}"
            return f"{lead}: {text}"
        return text

    def __str__(self) -> str:
        return self.render()

    def __reduce__(self):  # keeps param/value across processes (worker errors reach the CLI whole)
        return _rebuild, (self.message, self.param, self.value, self.also)


class Interrupted(Exception):
    """The user interrupted (Ctrl-C, SIGTERM) at a point where the message says what was
    kept; the CLI prints ``yawtune: <message>`` and exits with status 130."""


class InternalError(Exception):
    """yawtune contradicted itself (e.g. a study's value and the canonical re-score of its
    best set disagree): not the user's input, so the CLI prints ``yawtune: internal error:
    <message>`` and exits with status 1, and nothing that depends on the result is written."""


NOTHING_STORED = "interrupted before the first trial; nothing stored"


def _rebuild(message, param, value, also) -> YawtuneError:
    return YawtuneError(message, param=param, value=value, also=also)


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
