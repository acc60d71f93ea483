"""``python -m flatland_ppl.cli``: the ``flatland`` command."""

from flatland_ppl.cli import entry

entry()
