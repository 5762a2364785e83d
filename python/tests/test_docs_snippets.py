"""Every Python snippet of the docs runs.

Each fenced block whose info string is exactly ``python`` in ``README.md``,
``python/README.md``, ``docs/*.md`` and ``docs/guide/*.md`` is one test case
(id ``FILE:LINE``, the line of its opening fence). It runs in a fresh
namespace, with the current directory set to a temporary directory that
holds symlinks ``configs``, ``weights``, ``examples``, ``docs`` and
``python`` to the repository's, so that relative paths in the docs
(``weights/lstm-h64.safetensors``) resolve and files the snippet writes
(``run.mcap``) land in the temporary directory. A traceback names the
Markdown file and its line. A block tagged ``python no-run`` is only
compiled, not run: that tag is for snippets that need PyTorch, which
scripts/test.sh does not install (Ray and the mcap reader it does install,
so their snippets run). Any other info string that names Python (``py``,
``python3``, ``python norun``) fails the test, so no block escapes by its
tag.
"""

from __future__ import annotations

import re
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import List

import pytest

# python/tests/test_docs_snippets.py -> the repository root. The tests run
# from outside the source tree (scripts/test.sh), so not from the cwd.
ROOT = Path(__file__).resolve().parents[2]

#: The Markdown files searched, as glob patterns relative to ROOT.
DOCS = ("README.md", "python/README.md", "docs/*.md", "docs/guide/*.md")

#: The repository directories a snippet sees in its working directory.
LINKED = ("configs", "weights", "examples", "docs", "python")

# An opening fence: up to three spaces (more inside list items), three or
# more backticks or tildes, then the info string (no backtick in it after
# backticks).
_OPEN = re.compile(r"^(?P<indent> *)(?P<fence>`{3,}|~{3,})(?P<info>.*)$")


@dataclass
class Block:
    """A fenced code block: its info string, the 1-based line of its
    opening fence, and its text (the fence's indentation removed)."""

    info: str
    line: int
    code: str


def fenced_blocks(text: str) -> List[Block]:
    """Every fenced code block of a Markdown text, in order.

    A block closes at a line of only the same fence character, at least as
    many of them as opened it, so a ```` fence can hold ``` lines and a
    ``~~~`` fence can hold backtick fences. An unclosed block runs to the
    end of the text (as in CommonMark).
    """
    blocks: List[Block] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        m = _OPEN.match(lines[i])
        if not m or (m["fence"][0] == "`" and "`" in m["info"]):
            i += 1
            continue
        fence, indent, start = m["fence"], len(m["indent"]), i
        close = re.compile(r"^ *" + re.escape(fence[0]) + "{%d,} *$" % len(fence))
        body: List[str] = []
        i += 1
        while i < len(lines) and not close.match(lines[i]):
            line = lines[i]
            # Remove the opening fence's indentation (no more than the line has).
            strip = min(indent, len(line) - len(line.lstrip(" ")))
            body.append(line[strip:])
            i += 1
        blocks.append(Block(m["info"].strip(), start + 1, "\n".join(body) + "\n"))
        i += 1  # past the closing fence
    return blocks


#: The info string of a block that is compiled but not run.
NO_RUN = "python no-run"

# Info strings that name Python some other way (`py`, `python3`, `pycon`,
# `ipython`, `python norun`): refused, since they would be neither run nor
# compiled.
_PYTHONISH = re.compile(r"^(py|python\S*|ipython\S*|pycon)(\s|$)", re.IGNORECASE)


def python_blocks(text: str) -> List[Block]:
    """The blocks to run: info string exactly ``python``."""
    return [b for b in fenced_blocks(text) if b.info == "python"]


def no_run_blocks(text: str) -> List[Block]:
    """The blocks tagged ``python no-run``: compiled, not run."""
    return [b for b in fenced_blocks(text) if b.info == NO_RUN]


def mistagged_blocks(text: str) -> List[Block]:
    """Blocks whose info string names Python but is neither ``python`` nor
    ``python no-run``."""
    return [
        b
        for b in fenced_blocks(text)
        if _PYTHONISH.match(b.info) and b.info not in ("python", NO_RUN)
    ]


def _doc_files() -> List[Path]:
    files: List[Path] = []
    for pattern in DOCS:
        files.extend(sorted(ROOT.glob(pattern)))
    return files


def _snippets(select=python_blocks):
    cases = []
    for path in _doc_files():
        rel = path.relative_to(ROOT).as_posix()
        for block in select(path.read_text(encoding="utf-8")):
            cases.append(pytest.param(path, block, id=f"{rel}:{block.line}"))
    return cases


SNIPPETS = _snippets()

#: How many ``python`` blocks the docs held when this was written (one each
#: in python/README.md, docs/guide/python.md, docs/guide/replay.md and
#: docs/guide/foxglove.md). Fewer means the collector, or a docs move, lost
#: them.
MIN_SNIPPETS = 4


def test_the_snippets_are_found():
    """The collector sees the docs: an empty (or shrunken) collection would
    pass every run."""
    assert (ROOT / "python" / "pyproject.toml").is_file(), ROOT
    ids = [p.id for p in SNIPPETS]
    assert len(ids) >= MIN_SNIPPETS, (
        f"only {len(ids)} ```python blocks found in {', '.join(DOCS)}, "
        f"expected at least {MIN_SNIPPETS}: {ids}"
    )
    for doc in ("python/README.md", "docs/guide/python.md"):
        assert any(i.startswith(f"{doc}:") for i in ids), (doc, ids)


def test_python_blocks_are_tagged_python_or_no_run():
    bad = [
        f"{path.relative_to(ROOT).as_posix()}:{b.line}: ```{b.info}"
        for path in _doc_files()
        for b in mistagged_blocks(path.read_text(encoding="utf-8"))
    ]
    assert not bad, (
        "blocks that name Python but would not run; tag them ```python "
        f"(or ```{NO_RUN} for PyTorch):\n" + "\n".join(bad)
    )


def test_no_run_blocks_compile():
    """A ``python no-run`` block is not run, but its syntax is checked."""
    broken = []
    for param in _snippets(no_run_blocks):
        path, block = param.values
        try:
            compile("\n" * block.line + block.code, str(path), "exec")
        except SyntaxError as e:
            broken.append(f"{param.id}: {e}")
    assert not broken, "\n".join(broken)


@pytest.mark.parametrize(("path", "block"), SNIPPETS)
def test_snippet_runs(path: Path, block: Block, tmp_path, monkeypatch):
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    rel = path.relative_to(ROOT).as_posix()
    # Padded so that the traceback's line numbers are the Markdown file's.
    source = "\n" * block.line + block.code
    code = compile(source, str(path), "exec")
    try:
        exec(code, {"__name__": "__main__"})
    except Exception as e:  # noqa: BLE001 - reported with its place in the docs
        where = traceback.extract_tb(e.__traceback__)
        lines = [f.lineno for f in where if f.filename == str(path)]
        at = f"{rel}:{lines[-1]}" if lines else f"{rel}:{block.line}"
        pytest.fail(
            f"the Python block at {rel}:{block.line} fails at {at}: "
            f"{type(e).__name__}: {e}\n\n{traceback.format_exc()}",
            pytrace=False,
        )


# The collector itself, on an inline text.
SAMPLE = """\
# Title

```python
a = 1
```

```python no-run
import torch
```

```py
b = 2
```

````markdown
An example of a doc:
```python
not_a_block = True
```
````

~~~
```python
also_not = True
~~~

- a list item:

  ```python
  def f():
      return 3
  ```

```inline``` code is no fence, nor is ``this``

```python
unclosed = 4
"""


def test_collector_tags_no_run_and_nested_fences():
    blocks = fenced_blocks(SAMPLE)
    assert [(b.info, b.line) for b in blocks] == [
        ("python", 3),
        ("python no-run", 7),
        ("py", 11),
        ("markdown", 15),
        ("", 22),
        ("python", 29),
        ("python", 36),
    ]
    # The ```` block holds the ``` lines; the ~~~ block the backtick fence.
    assert blocks[3].code == "An example of a doc:\n```python\nnot_a_block = True\n```\n"
    assert blocks[4].code == "```python\nalso_not = True\n"
    run = python_blocks(SAMPLE)
    assert [b.line for b in run] == [3, 29, 36]
    assert run[0].code == "a = 1\n"
    # A fence inside a list item loses the item's indentation, not the code's.
    assert run[1].code == "def f():\n    return 3\n"
    ns: dict = {}
    exec(run[1].code, ns)
    assert ns["f"]() == 3
    # An unclosed block runs to the end.
    assert run[2].code == "unclosed = 4\n"
    assert [b.line for b in no_run_blocks(SAMPLE)] == [7]
    # ```py names Python but is neither tag; ```markdown and ``` do not.
    assert [(b.info, b.line) for b in mistagged_blocks(SAMPLE)] == [("py", 11)]
    for info in ("python3", "pycon", "ipython", "python norun", "Python", "py title=x"):
        assert [b.info for b in mistagged_blocks(f"```{info}\nx = 1\n```\n")] == [info], info
    for info in ("python", "python no-run", "pyproject", "text", "sh", "toml"):
        assert mistagged_blocks(f"```{info}\nx = 1\n```\n") == [], info
