"""``python -m flatland_ppl.cli``: the ``flatland`` command."""

import sys

from flatland_ppl.cli import main

sys.exit(main())
