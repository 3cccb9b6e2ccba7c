"""The documentation's examples, run: a page that drifts from what the commands print fails.

Every fenced block of type ``console`` in README.md and docs/*.md is a terminal session:
a line beginning ``$ `` is a command, and the lines up to the next command are what it
prints. A command whose line ends in ``\\`` goes on over the next line, and a
here-document (``$ cat > first.toml <<'EOF'``, the file's lines, ``EOF``) belongs to its
command, so a page writes the files it shows in the same block.

A page's commands run in order, each by ``bash -c``, in one temporary folder that links
the repository's ``meshes/`` and ``scripts/``. ``assemble`` there is
``sys.executable -m assembly.cli`` and ``python`` is ``sys.executable``, with
``PYTHONPATH`` at the repository root and no display (pictures are written off-screen).

What a command prints is its stdout and stderr together, in the order a terminal shows
them (unbuffered; a carriage return overwrites its line; blanks at the ends of lines and
blank lines at the end dropped). It must match the block's lines in order, all of them:
``...`` within a line stands for any text, and a line of only ``...`` for any number of
lines, none included. Timings and other figures that vary from run to run are written
``...``; figures that do not vary (iterations, statuses, cut lengths) are written out.
Every command must exit 0; a page shows another exit status by ending the command with
``; echo "exit $?"``, whose line is then part of the output.

Two kinds of progress line appear only where the machine is slow enough: a stage that took
over a second (``counted the freedoms: 1.3 s``) and a long solve's iterations
(``  iteration 12: energy ...  gradient ...``). They are left out on both sides before the
comparison, so a page may show them or not.

Blocks that are not run use another fence type: ``sh`` for the quick start's
``pip install -e ".[test]"`` (which CI itself runs), the whole test suite and the
benchmarks (minutes each); ``toml`` and ``python`` for fragments.
"""

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINKED = ("meshes", "scripts")  # linked into the folder the commands run in
TIMEOUT = 300  # seconds one command may take
ANY_LINES = "..."
# a stage over a second, or a long solve's iteration; a page may write ``...`` for a figure
PROGRESS = re.compile(
    r"[^\s:][^:]*: (\d+\.\d|\.\.\.) s|  iteration (\d+|\.\.\.): energy \S+  gradient \S+"
)

FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>`{3,}|~{3,})\s*(?P<info>[^`\s]*)")
HEREDOC = re.compile(r"<<-?\s*(['\"]?)(?P<word>[A-Za-z_]\w*)\1")


@dataclass
class Command:
    """One command of a page: the text bash runs, the lines it should print, and the
    line of the page (from 1) it is written on."""

    text: str
    expected: list[str]
    line: int


def console_blocks(text):
    """``[(line of the block's first line, [lines])]``: the ``console`` blocks of a page."""
    blocks, lines = [], text.splitlines()
    i = 0
    while i < len(lines):
        opened = FENCE.match(lines[i])
        if not opened:
            i += 1
            continue
        indent, fence = opened["indent"], opened["fence"]
        closing = re.compile(rf"^\s*{re.escape(fence[0])}{{{len(fence)},}}\s*$")
        body, i = [], i + 1
        start = i + 1
        while i < len(lines) and not closing.match(lines[i]):
            line = lines[i]
            body.append(line[len(indent) :] if line.startswith(indent) else line.lstrip())
            i += 1
        i += 1
        if opened["info"] == "console":
            blocks.append((start, body))
    return blocks


def parse_block(start, lines):
    """The ``Command`` list of one console block; ``ValueError`` where the block does not
    begin with a command or a here-document has no end."""
    commands, i = [], 0
    while i < len(lines):
        if not lines[i].startswith("$ "):
            raise ValueError(f"line {start + i}: a console block's lines follow a `$ ` command")
        line_number, text = start + i, lines[i][2:]
        i += 1
        while text.endswith("\\") and i < len(lines):
            text += "\n" + lines[i]
            i += 1
        for heredoc in HEREDOC.finditer(text):
            word = heredoc["word"]
            while i < len(lines) and lines[i] != word:
                text += "\n" + lines[i]
                i += 1
            if i == len(lines):
                raise ValueError(f"line {line_number}: the here-document has no {word} line")
            text += "\n" + word
            i += 1
        expected = []
        while i < len(lines) and not lines[i].startswith("$ "):
            expected.append(lines[i])
            i += 1
        commands.append(Command(text, trimmed(expected), line_number))
    return commands


def page_commands(text):
    """Every command of a page's console blocks, in order."""
    return [
        command for start, lines in console_blocks(text) for command in parse_block(start, lines)
    ]


def trimmed(lines):
    """Lines without blanks at their ends, and without blank lines at the end."""
    lines = [line.rstrip() for line in lines]
    while lines and not lines[-1]:
        lines.pop()
    return lines


def terminal(output):
    """The lines a terminal shows for ``output``: a carriage return takes the cursor back
    to the start of the line, and what follows overwrites what was there."""
    shown = []
    for line in output.replace("\r\n", "\n").split("\n"):
        screen = []
        for piece in line.split("\r"):
            screen[: len(piece)] = piece
        shown.append("".join(screen))
    return trimmed(shown)


def line_pattern(expected):
    """The regular expression of one expected line: ``...`` stands for any text."""
    return re.compile(".*".join(re.escape(piece) for piece in expected.split("...")))


def without_progress(lines):
    """The lines less those of ``PROGRESS``, which only a slow enough run prints."""
    return [line for line in lines if not PROGRESS.fullmatch(line)]


def matches(expected, actual):
    """Whether the ``actual`` lines are the ``expected`` ones, in order and all of them;
    an expected line of only ``...`` stands for any number of lines. Progress lines
    (``PROGRESS``) on either side are left out."""
    expected, actual = without_progress(expected), without_progress(actual)
    patterns = [None if line.strip() == ANY_LINES else line_pattern(line) for line in expected]
    reached = {0}  # the actual lines matched so far, for each way through the expected ones
    for pattern in patterns:
        if pattern is None:
            reached = set(range(min(reached), len(actual) + 1)) if reached else set()
        else:
            reached = {j + 1 for j in reached if j < len(actual) and pattern.fullmatch(actual[j])}
    return len(actual) in reached


def environment(bin_folder):
    """The commands' environment: ``assemble`` and ``python`` first on the PATH, the
    repository on PYTHONPATH, output unbuffered (so stdout and stderr keep their order),
    and no display."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(
        PATH=f"{bin_folder}{os.pathsep}{env.get('PATH', '')}",
        PYTHONPATH=str(ROOT),
        PYTHONUNBUFFERED="1",
        COLUMNS="80",
    )
    return env


def commands_folder(tmp_path):
    """``(folder the commands run in, bin folder)``: the first links meshes/ and scripts/,
    the second holds ``assemble`` and ``python``."""
    work, bin_folder = tmp_path / "work", tmp_path / "bin"
    work.mkdir()
    bin_folder.mkdir()
    for name in LINKED:
        (work / name).symlink_to(ROOT / name, target_is_directory=True)
    wrappers = {"assemble": f'"{sys.executable}" -m assembly.cli', "python": f'"{sys.executable}"'}
    for name, command in wrappers.items():
        wrapper = bin_folder / name
        wrapper.write_text(f'#!/bin/sh\nexec {command} "$@"\n')
        wrapper.chmod(0o755)
    return work, bin_folder


def run(command, folder, env):
    """``(exit status, lines shown)`` of one command run by bash in ``folder``."""
    done = subprocess.run(
        ["bash", "-c", command.text],
        cwd=folder,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        timeout=TIMEOUT,
    )
    return done.returncode, terminal(done.stdout.decode("utf-8", errors="replace"))


def difference(page, command, status, shown):
    """The failure's text: where the command is, what it should print and what it did."""
    return "\n".join(
        [
            f"{page.relative_to(ROOT)}:{command.line}: $ {command.text.splitlines()[0]}",
            f"exit status {status}" + ("" if status == 0 else " (expected 0)"),
            "expected:",
            *(f"    {line}" for line in command.expected),
            "printed:",
            *(f"    {line}" for line in shown),
        ]
    )


def shown_pages():
    """The pages with console blocks (the others show no command to run)."""
    return [page for page in PAGES if page_commands(page.read_text(encoding="utf-8"))]


@pytest.mark.parametrize("page", shown_pages(), ids=lambda page: str(page.relative_to(ROOT)))
def test_a_page_prints_what_it_shows(page, tmp_path):
    commands = page_commands(page.read_text(encoding="utf-8"))
    folder, bin_folder = commands_folder(tmp_path)
    env = environment(bin_folder)
    for command in commands:
        status, shown = run(command, folder, env)
        if status != 0 or not matches(command.expected, shown):
            pytest.fail(difference(page, command, status, shown), pytrace=False)


# The matcher and the parser themselves.


def test_lines_match_exactly_in_order():
    assert matches(["a", "b"], ["a", "b"])
    assert not matches(["a", "b"], ["b", "a"])
    assert not matches(["a", "b"], ["a", "c"])
    assert not matches(["a"], ["a", "b"])  # a line printed that the page does not show
    assert not matches(["a", "b"], ["a"])  # a line shown that is not printed
    assert matches([], [])
    assert not matches([], ["a"])


def test_dots_in_a_line_stand_for_any_text():
    assert matches(["took ... s"], ["took 0.066 s"])
    assert matches(["took ... s"], ["took  s"])
    shown = ["energy 6.092e+03 -> ..., 7 iterations"]
    assert matches(shown, ["energy 6.092e+03 -> 1e-9, 7 iterations"])
    assert not matches(shown, ["energy 6.092e+03 -> 1e-9, 8 iterations"])
    assert not matches(["took ... s"], ["took 0.066 ms"])
    assert matches(["a (1+2) [x]*"], ["a (1+2) [x]*"])  # other characters are literal
    assert not matches(["a.c"], ["abc"])


def test_a_line_of_dots_stands_for_any_number_of_lines():
    assert matches(["first", "...", "last"], ["first", "last"])
    assert matches(["first", "...", "last"], ["first", "x", "y", "last"])
    assert matches(["..."], [])
    assert matches(["..."], ["x", "y"])
    assert not matches(["first", "...", "last"], ["first", "x", "y"])
    assert matches(["...", "b", "...", "b"], ["b", "b", "b"])
    assert not matches(["...", "c", "..."], ["a", "b"])


def test_progress_lines_are_left_out_on_both_sides():
    shown = ["solved", "wrote out/"]
    printed = ["read a.toml: 1.2 s", "  iteration 4: energy 1.000e+00  gradient 2.00e-01"]
    assert matches(
        shown, [printed[0], "solved", printed[1], "counted the freedoms: 3.0 s", "wrote out/"]
    )
    assert matches(["counted the freedoms: ... s", *shown], shown)
    assert not matches(shown, ["solved", "wrote out/: done", "wrote out/"])
    assert not matches(shown, ["solved in 1.2 s", "wrote out/"])


def test_a_terminal_overwrites_at_a_carriage_return():
    assert terminal("batch [..] 0/2\rbatch [#.] 1/2\rbatch [##] 2/2\nwrote out/\n") == [
        "batch [##] 2/2",
        "wrote out/",
    ]
    assert terminal("abcdef\rxy\n\n\n") == ["xycdef"]
    assert terminal("a  \r\nb\n") == ["a", "b"]


def test_a_block_is_parsed_into_commands_with_their_files_and_outputs():
    page = "\n".join(
        [
            "Text.",
            "",
            "```console",
            "$ cat > a.toml <<'EOF'",
            "x = 1",
            "",
            "EOF",
            "$ assemble check a.toml \\",
            "    --method sqp",
            "checked",
            "...",
            '$ echo done; echo "exit $?"',
            "done",
            "exit 0",
            "```",
            "",
            "```sh",
            "$ pip install -e .",
            "```",
        ]
    )
    first, second, third = page_commands(page)
    assert first.text == "cat > a.toml <<'EOF'\nx = 1\n\nEOF" and first.expected == []
    assert first.line == 4
    assert second.text == "assemble check a.toml \\\n    --method sqp"
    assert second.expected == ["checked", "..."]
    assert third.expected == ["done", "exit 0"]
    with pytest.raises(ValueError, match="no EOF line"):
        page_commands("```console\n$ cat > a <<EOF\nx\n```\n")
    with pytest.raises(ValueError, match="follow a"):
        page_commands("```console\nprinted\n```\n")


def test_a_command_that_prints_otherwise_fails_its_page(tmp_path):
    folder, bin_folder = commands_folder(tmp_path)
    env = environment(bin_folder)
    command = Command("echo one; echo two >&2; python -c 'print(3)'", ["one", "two", "3"], 1)
    status, shown = run(command, folder, env)
    assert status == 0 and matches(command.expected, shown)
    assert not matches(["one", "3", "two"], shown)
    status, shown = run(Command("ls meshes/demo.toml; exit 2", [], 1), folder, env)
    assert status == 2 and shown == ["meshes/demo.toml"]


def test_the_readme_and_the_command_pages_show_commands():
    shown = {page.relative_to(ROOT).as_posix() for page in shown_pages()}
    assert {"README.md", "docs/commands.md", "docs/getting-started.md"} <= shown
