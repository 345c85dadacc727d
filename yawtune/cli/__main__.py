"""``python -m yawtune.cli``: the same as ``python -m yawtune``."""

from . import main

main()
