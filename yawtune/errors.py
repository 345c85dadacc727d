"""The one exception type that reaches a user as a one-line message.

Library code raises :class:`YawtuneError` for every problem with the user's input
(files, options, parameters). The CLI prints ``yawtune: error: <message>`` and exits
with status 2; anything else that escapes is a bug and keeps its traceback.
"""


class YawtuneError(Exception):
    """Bad input: a file, an option or a parameter. The message is shown as is."""
