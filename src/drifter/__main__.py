"""``python -m drifter``: the ``drifter`` command (:func:`drifter.cli.main`)."""

import sys

from drifter.cli import main

sys.exit(main())
