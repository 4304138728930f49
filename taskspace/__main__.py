"""``python -m taskspace``: the same program as the ``taskspace`` command."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
