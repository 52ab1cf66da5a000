"""Every fenced code block in README.md and docs/*.md runs as written.

* ```python blocks (and ```pycon blocks, or python blocks made of ``>>>`` lines, run
  as doctests) of one file run in order in one fresh namespace per file: a later block
  may use names that an earlier block of the same file defined, and a name nobody
  defined fails.
* ```bash / ```sh / ```console blocks run line by line (a trailing backslash continues
  a line) with ``bash -c``, with the venv's ``bin`` first on ``PATH`` (so ``ddff`` is
  the installed console script and ``python`` this interpreter); a nonzero exit fails.
  In ```console blocks only the ``$ `` lines are commands; the rest is their output,
  and it must be what the command prints now (stderr, then stdout; trailing blanks
  ignored): a pasted transcript cannot go stale.
* All blocks of one file share a fresh temporary working directory, so a file written
  by one block can be read by a later one, and nothing is written into the repository.
* ```text blocks and blocks without a language are not code (output samples, file
  formats, diagrams) and are not run. Any other language is an error: say what the
  block is.
* README.md is also run as a new user runs it (``test_readme_in_a_fresh_shell``, in the
  long profile: ``-m long``, which CI runs): its blocks in order, as one script in a fresh
  ``bash`` whose environment has no venv on ``PATH``, after the part of the README's
  set-up lines that makes the shell they leave (``. .venv/bin/activate``), with ``.venv``
  the venv running these tests. Its ``ddff`` is the installed console script, started
  once per command (~14 s in all, against ~6 s in-process).
* A block is skipped only when an explicit marker precedes it (blank lines between
  are allowed)::

      <!-- doc-test: skip (reason) -->

  and every skip must be listed in ``EXPECTED_SKIPS`` below.
* A ``DeprecationWarning`` from ddff (an old name, see docs/glossary.md) fails the
  block: documentation uses the new names.
"""

from __future__ import annotations

import contextlib
import doctest
import io
import os
import re
import shlex
import subprocess
import sys
import textwrap
import time
import warnings
from contextlib import redirect_stdout
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOC_FILES = [README, *sorted((ROOT / "docs").glob("*.md"))]
#: What each of the README's two set-up lines runs before its own work: the shell they
#: leave has the venv active, the shell every later block of the README and docs runs in.
ACTIVATE = ". .venv/bin/activate"

PYTHON = {"python", "py", "python3"}
PYCON = {"pycon"}
SHELL = {"bash", "sh", "shell"}
CONSOLE = {"console"}
NOT_CODE = {"", "text"}

#: Every skipped block: (file relative to the repository root, the reason in its marker).
EXPECTED_SKIPS = {
    ("README.md", "creates a venv and installs the package; .ci/run runs its test line"),
    ("docs/paper-notes.md", "a 3000-design random search; its output is pasted below"),
}

#: Seconds one shell command may take.
COMMAND_TIMEOUT_S = 300

_FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})\s*(?P<info>[^`]*?)\s*$")
_SKIP = re.compile(r"^\s*<!--\s*doc-test:\s*skip\s*\((?P<reason>.+)\)\s*-->\s*$")
_MARKER_LIKE = re.compile(r"<!--\s*doc-test", re.IGNORECASE)


@dataclass
class Block:
    path: Path
    index: int  # position among the file's fenced blocks
    line: int  # 1-based line of the opening fence
    lang: str
    code: str
    skip: str | None = None

    @property
    def rel(self) -> str:
        return self.path.relative_to(ROOT).as_posix()

    @property
    def id(self) -> str:
        return f"{self.rel}:{self.line}:{self.lang or 'plain'}"


def _dedent(line: str, indent: int) -> str:
    """``line`` without up to ``indent`` leading spaces (those of an indented fence)."""
    n = len(line) - len(line.lstrip(" "))
    return line[min(n, indent) :]


def parse_blocks(path: Path) -> list[Block]:
    """The fenced code blocks of a Markdown file, with their skip markers."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    pending: str | None = None  # reason of a skip marker waiting for its block
    pending_line = 0
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            s = _SKIP.match(lines[i])
            if s:
                if pending is not None:
                    raise AssertionError(f"{path.name}:{pending_line}: skip marker not followed by a code block")
                pending, pending_line = s.group("reason").strip(), i + 1
            elif _MARKER_LIKE.search(lines[i]):
                raise AssertionError(f"{path.name}:{i + 1}: malformed doc-test marker {lines[i].strip()!r}")
            elif lines[i].strip() and pending is not None:
                raise AssertionError(f"{path.name}:{pending_line}: skip marker not directly followed by a code block")
            i += 1
            continue
        fence, indent = m.group("fence"), len(m.group("indent"))
        info = m.group("info").strip()
        lang = info.split()[0].strip("{}.").lower() if info else ""
        body = []
        j = i + 1
        while j < len(lines):
            close = lines[j].strip()
            if close.startswith(fence[0] * len(fence)) and not close.strip(fence[0]):
                break
            body.append(_dedent(lines[j], indent))
            j += 1
        else:
            raise AssertionError(f"{path.name}:{i + 1}: unclosed code fence")
        blocks.append(Block(path, len(blocks), i + 1, lang, "\n".join(body) + "\n", pending))
        pending = None
        i = j + 1
    if pending is not None:
        raise AssertionError(f"{path.name}:{pending_line}: skip marker not followed by a code block")
    return blocks


ALL_BLOCKS = [b for p in DOC_FILES for b in parse_blocks(p)]
KNOWN = PYTHON | PYCON | SHELL | CONSOLE | NOT_CODE
RUNNABLE = [b for b in ALL_BLOCKS if b.lang in KNOWN - NOT_CODE or b.skip is not None]


def shell_commands(block: Block) -> list[str]:
    """The commands of a shell or console block, continuation lines joined."""
    out: list[str] = []
    current = ""
    for raw in block.code.splitlines():
        if block.lang in CONSOLE:
            if current:
                line = raw
            elif raw.startswith("$ "):
                line = raw[2:]
            else:
                continue  # output
        else:
            line = raw
        if not current and (not line.strip() or line.lstrip().startswith("#")):
            continue
        if line.rstrip().endswith("\\"):
            current += line.rstrip()[:-1]  # as bash: the backslash-newline disappears
            continue
        out.append(current + line)
        current = ""
    if current:
        out.append(current)
    return out


def console_outputs(block: Block) -> list[list[str]]:
    """The pasted output of each command of a console block (lines up to the next ``$ ``)."""
    outs: list[list[str]] = []
    continued = False
    for raw in block.code.splitlines():
        if raw.startswith("$ ") or continued:
            if not continued:
                outs.append([])
            continued = raw.rstrip().endswith("\\")
            continue
        if outs:
            outs[-1].append(raw.rstrip())
    return [o[: len(o) - next((i for i, v in enumerate(reversed(o)) if v), len(o))] for o in outs]


def _same_output(block: Block, cmd: str, expected: list[str], out: str, err: str) -> None:
    got = [line.rstrip() for line in (err + out).splitlines()]
    while got and not got[-1]:
        got.pop()
    if got != expected:
        import difflib

        diff = "\n".join(difflib.unified_diff(expected, got, "pasted", "printed now", lineterm=""))
        raise AssertionError(f"{block.id}: the output pasted under `{cmd}` is not what it prints now:\n{diff}")


def _old_names_fail() -> None:
    """Inside ``warnings.catch_warnings()``: a deprecated ddff name raises."""
    warnings.filterwarnings(
        "error", message=r".* is deprecated and will be removed in ddff", category=DeprecationWarning
    )


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONPATH", None)
    return env


@dataclass
class FileRun:
    """The shared state of one Markdown file: namespace, working directory, progress."""

    workdir: Path
    namespace: dict = field(default_factory=lambda: {"__name__": "__doc_test__"})
    done: dict[int, BaseException | None] = field(default_factory=dict)

    def run(self, block: Block) -> None:
        if block.index in self.done:
            err = self.done[block.index]
            if err is not None:
                raise err
            return
        err: BaseException | None = None
        try:
            if block.skip is None:
                if block.lang in SHELL | CONSOLE:
                    self._run_shell(block)
                elif block.lang in PYCON or (
                    block.lang in PYTHON and block.code.lstrip().startswith(">>>")
                ):
                    self._run_pycon(block)
                elif block.lang in PYTHON:
                    self._run_python(block)
        except BaseException as exc:  # noqa: BLE001 - recorded, re-raised below
            err = exc
        self.done[block.index] = err
        if err is not None:
            raise err

    @contextlib.contextmanager
    def _in_workdir(self):
        old = os.getcwd()
        os.chdir(self.workdir)
        try:
            yield
        finally:
            os.chdir(old)

    def _run_python(self, block: Block) -> None:
        code = compile(block.code, f"{block.rel}:{block.line}", "exec")
        with self._in_workdir(), warnings.catch_warnings():
            _old_names_fail()
            exec(code, self.namespace)  # noqa: S102 - running the documentation is the point

    def _run_pycon(self, block: Block) -> None:
        parser = doctest.DocTestParser()
        test = parser.get_doctest(block.code, self.namespace, block.id, str(block.path), block.line)
        runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        out = io.StringIO()
        with self._in_workdir(), warnings.catch_warnings(), redirect_stdout(out):
            _old_names_fail()
            result = runner.run(test, out=out.write, clear_globs=False)
        if result.failed:
            raise AssertionError(f"{block.id}: {result.failed} of {result.attempted} examples failed\n{out.getvalue()}")

    def _run_shell(self, block: Block) -> None:
        env = _environment()
        commands = shell_commands(block)
        expected = console_outputs(block) if block.lang in CONSOLE else [None] * len(commands)
        for cmd, pasted in zip(commands, expected, strict=True):
            t0 = time.perf_counter()
            argv = _plain_ddff_command(cmd)
            if argv is not None:
                # the console script is ddff.cli:main; calling it in-process saves the
                # ~1 s interpreter start-up and import per command (test_console_script
                # runs the installed script itself)
                code, out, err = self._run_ddff(argv)
                if code != 0:
                    raise AssertionError(
                        f"{block.id}: `{cmd}` exited with {code} after {time.perf_counter() - t0:.1f} s "
                        f"(cwd: a fresh temporary directory)\n--- stdout (tail) ---\n{out[-3000:]}\n"
                        f"--- stderr (tail) ---\n{err[-3000:]}"
                    )
                if pasted is not None:
                    _same_output(block, cmd, pasted, out, err)
                continue
            proc = subprocess.run(
                ["bash", "-c", cmd],
                cwd=self.workdir,
                env=env,
                capture_output=True,
                text=True,
                timeout=COMMAND_TIMEOUT_S,
                check=False,
            )
            if proc.returncode != 0:
                raise AssertionError(
                    f"{block.id}: `{cmd}` exited with {proc.returncode} after {time.perf_counter() - t0:.1f} s "
                    f"(cwd: a fresh temporary directory; bash -c {shlex.quote(cmd)})\n"
                    f"--- stdout (tail) ---\n{proc.stdout[-3000:]}\n--- stderr (tail) ---\n{proc.stderr[-3000:]}"
                )
            if pasted is not None:
                _same_output(block, cmd, pasted, proc.stdout, proc.stderr)


    def _run_ddff(self, argv: list[str]) -> tuple[int, str, str]:
        from contextlib import redirect_stderr

        from ddff.cli import main

        out, err = io.StringIO(), io.StringIO()
        with self._in_workdir(), redirect_stdout(out), redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse errors
                code = exc.code if isinstance(exc.code, int) else 1
        return int(code), out.getvalue(), err.getvalue()


def _plain_ddff_command(cmd: str) -> list[str] | None:
    """``argv`` of a line that is just ``ddff ARGS...`` (no pipes, redirections, chains;
    a trailing ``# comment`` may say anything)."""
    words = shlex.split(cmd, comments=True)
    if any(ch in " ".join(words) for ch in "|&;<>$`()"):
        return None
    return words[1:] if words and words[0] == "ddff" else None


def test_console_script_is_installed():
    """The ``ddff`` console script itself (the doc blocks call its entry point in-process)."""
    proc = subprocess.run(["ddff", "--version"], env=_environment(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.startswith("ddff "), proc.stderr


_RUNS: dict[Path, FileRun] = {}


@pytest.fixture
def file_run(tmp_path_factory: pytest.TempPathFactory):
    def get(block: Block) -> FileRun:
        if block.path not in _RUNS:
            _RUNS[block.path] = FileRun(tmp_path_factory.mktemp(block.path.stem.replace(".", "_")))
        return _RUNS[block.path]

    return get


@pytest.mark.parametrize("block", RUNNABLE, ids=[b.id for b in RUNNABLE])
def test_block_runs(block: Block, file_run) -> None:
    """The block runs as written (earlier blocks of its file run first, once)."""
    if block.skip is not None:
        pytest.skip(f"marked in the doc: {block.skip}")
    run = file_run(block)
    for earlier in ALL_BLOCKS:
        if earlier.path == block.path and earlier.index < block.index and earlier in RUNNABLE:
            try:
                run.run(earlier)
            except BaseException:  # noqa: BLE001 - reported by that block's own test
                pass
    run.run(block)


def _readme_setup_lines() -> list[str]:
    """The README's first block: its two set-up commands."""
    first = parse_blocks(README)[0]
    assert first.skip is not None and first.line < 10, "the README opens with its set-up block"
    return shell_commands(first)


def test_readme_setup_leaves_the_venv_active_and_ci_runs_its_test_line() -> None:
    """Both set-up lines make a venv and activate it before their work, so the shell they
    leave runs the later blocks as written; CI runs the second line itself."""
    lines = _readme_setup_lines()
    assert len(lines) == 2, lines
    for line in lines:
        assert line.startswith(f"python3 -m venv .venv && {ACTIVATE} && "), line
    assert lines[0].endswith("ddff reproduce --out out") and lines[1].endswith("python -m pytest"), lines
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert lines[1] in ci, ".ci/run must run the README's test line as written"


def _fresh_shell_environment() -> dict[str, str]:
    """The environment of a new shell: no venv active, none on ``PATH`` (this one or another)."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    path = [d for d in env.get("PATH", "").split(os.pathsep) if d and not os.path.isfile(os.path.join(d, "activate"))]
    env["PATH"] = os.pathsep.join(path)
    return env


def _readme_script() -> str:
    """Every block of the README after the set-up, in order, as one bash script."""
    parts = ["set -euo pipefail", "trap 'echo \"exit $? at: $BASH_COMMAND\" >&2' ERR", ACTIVATE]
    for block in parse_blocks(README)[1:]:
        if block.lang in NOT_CODE:
            continue
        assert block.skip is None, f"{block.id}: a skipped block after the set-up"
        assert block.lang in SHELL | PYTHON, f"{block.id}: the README's fresh-shell run takes bash and python blocks"
        parts.append(f"echo '### {block.id}' >&2")
        if block.lang in SHELL:
            parts.append(block.code)
        else:
            assert "DDFF_README_PYTHON" not in block.code
            parts.append(f"python - <<'DDFF_README_PYTHON'\n{block.code}DDFF_README_PYTHON")
    return "\n".join(parts) + "\n"


@pytest.mark.long
def test_readme_in_a_fresh_shell(tmp_path: Path) -> None:
    """The README as a new user runs it: after the set-up lines (their venv is the one
    running these tests), every later block in order, in one fresh bash, as written."""
    venv = Path(sys.prefix)
    if not (venv / "bin" / "activate").is_file():
        pytest.skip("the tests do not run from a venv: there is no .venv/bin/activate to source")
    (tmp_path / ".venv").symlink_to(venv, target_is_directory=True)
    env = _fresh_shell_environment()
    before = subprocess.run(["bash", "-c", "command -v ddff"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert before.returncode != 0, f"ddff is on PATH before the venv is active ({before.stdout.strip()})"
    proc = subprocess.run(["bash", "-c", _readme_script()], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=3 * COMMAND_TIMEOUT_S, check=False)  # fmt: skip
    assert proc.returncode == 0, (
        f"README.md in a fresh shell exited with {proc.returncode}\n--- stderr (tail) ---\n{proc.stderr[-4000:]}\n"
        f"--- stdout (tail) ---\n{proc.stdout[-2000:]}"
    )


def test_every_block_has_a_known_language() -> None:
    """Code is python/pycon/bash/sh/console; everything else is ```text (or no language)."""
    bad = [f"{b.id} ({b.lang!r})" for b in ALL_BLOCKS if b.lang not in KNOWN]
    assert not bad, "use ```text for output samples, file formats and diagrams:\n" + "\n".join(bad)


def test_skipped_blocks_are_the_listed_ones() -> None:
    """Every skip marker is deliberate: the skipped blocks are exactly EXPECTED_SKIPS."""
    found = {(b.rel, b.skip) for b in ALL_BLOCKS if b.skip is not None}
    assert found == EXPECTED_SKIPS


def test_no_reference_outside_the_repository() -> None:
    """Nothing in the repository cites a file outside it: not the reading notes the
    project started from (their content is docs/paper-notes.md), not an absolute path."""
    outside = "NOTES" + ".md"  # spelled so that this test does not cite it itself
    offenders = []
    files = DOC_FILES + [ROOT / "benchmarks" / "README.md"]
    files += sorted((ROOT / "src").rglob("*.py")) + sorted((ROOT / "tests").glob("*.py"))
    for path in files:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if outside in line or (".." + "/shared") in line:
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
            elif path.suffix == ".md" and re.search(r"(?<![\w.])/(work|home|tmp|Users)/", line):
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


def test_cited_docs_exist() -> None:
    """Every ``docs/*.md`` (and ``benchmarks/README.md``) a doc names exists."""
    missing = []
    for path in DOC_FILES + [ROOT / "benchmarks" / "README.md"]:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for ref in re.findall(r"(?:docs|benchmarks)/[\w.-]+\.md", line):
                if not (ROOT / ref).exists():
                    missing.append(f"{path.relative_to(ROOT)}:{n}: {ref}")
    assert not missing, "\n".join(missing)


def test_cited_sections_of_paper_notes_exist() -> None:
    """``docs/paper-notes.md, "Heading"`` citations name a heading that exists (prefix match)."""
    notes = (ROOT / "docs" / "paper-notes.md").read_text(encoding="utf-8")
    headings = [h.strip() for h in re.findall(r"^## (.+)$", notes, flags=re.M)]
    bad = []
    sources = [*DOC_FILES, ROOT / "benchmarks" / "README.md", *sorted((ROOT / "src" / "ddff").glob("*.py"))]
    sources += [p for p in sorted((ROOT / "tests").glob("*.py")) if p.name != Path(__file__).name]
    for path in sources:
        text = path.read_text(encoding="utf-8")
        for m in re.finditer(r"paper-notes\.md[`'\"]*,?\s*(?:section\s*)?[\"*“]([^\"*”]+)[\"*”]", text):
            cited = " ".join(m.group(1).split())
            if not any(h.startswith(cited) or cited.startswith(h) for h in headings):
                bad.append(f"{path.relative_to(ROOT)}: {cited!r}")
    assert not bad, "unknown sections of docs/paper-notes.md:\n" + "\n".join(bad) + f"\nheadings: {headings}"


def test_parser_sees_markers_and_languages(tmp_path: Path) -> None:
    """The block parser itself: languages, skip markers, console prompts, continuations."""
    md = tmp_path / "x.md"
    md.write_text(
        textwrap.dedent(
            """\
            # t
            ```python
            a = 1
            ```
            <!-- doc-test: skip (needs the machine) -->

            ```bash
            rm -rf /
            ```
            ```console
            $ echo one \\
              two
            one two
            ```
            ```
            not code
            ```
            """
        ),
        encoding="utf-8",
    )
    blocks = parse_blocks(md)
    assert [(b.lang, b.skip) for b in blocks] == [
        ("python", None),
        ("bash", "needs the machine"),
        ("console", None),
        ("", None),
    ]
    assert shell_commands(blocks[2]) == ["echo one   two"]  # as bash joins it


def test_readme_layout_lists_every_module_once():
    """README "Layout": every module of src/ddff in the table, none twice, none that is gone."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    table = text[text.index("## Layout") :].split("\n## ")[0]
    first_cells = [ln.split("|")[1] for ln in table.splitlines() if ln.startswith("| `")]
    listed = [m for cell in first_cells for m in re.findall(r"`([A-Za-z_0-9]+\.py)`", cell)]
    modules = sorted(p.name for p in (ROOT / "src" / "ddff").glob("*.py"))
    assert sorted(listed) == modules, set(listed) ^ set(modules)
