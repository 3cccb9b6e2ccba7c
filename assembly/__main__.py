"""``python -m assembly``: the ``assemble`` command."""

from assembly.command import entry

entry()
