"""``python -m assembly``: the ``assemble`` command."""

from assembly.cli.entry import entry

entry()
