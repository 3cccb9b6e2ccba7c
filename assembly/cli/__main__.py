"""``python -m assembly.cli``: the ``assemble`` command."""

from assembly.cli.entry import entry

entry()
