"""``python -m dirac.cli``: the same as the ``dirac`` command."""

import sys

from . import main

sys.exit(main())
