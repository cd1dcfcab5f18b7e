"""``python -m drifter``: the ``drifter`` command (:func:`drifter.cli.main`)."""

import sys

from drifter.cli import main

if __name__ == "__main__":
    sys.exit(main())
