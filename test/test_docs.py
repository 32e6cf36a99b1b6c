"""README.md is a manual: at most 500 lines with a contents list; and what it, docs/ and
ARCHITECTURE.md link to or name (files, sections, modules, commands and their options, the
tracker's parameters) exists."""

from __future__ import annotations

import argparse
import importlib
import re
import unicodedata
from pathlib import Path

import pytest

from graph_helpers import ROOT

README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [README, *DOCS, ROOT / "ARCHITECTURE.md"]
MAX_README_LINES = 500

# Pages other branches are writing; linked from the README before they are merged. The lead removes
# each name here once its page is on main (then a missing page fails like any other link).
EXPECTED_SOON: set[str] = set()

# Paths the README may name that a clean clone only has after `voxpose setup` (git-ignored).
GENERATED = ("ros2_ws/.venv", "ros2_ws/build", "ros2_ws/install", "ros2_ws/log")

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
INLINE_CODE = re.compile(r"`([^`]+)`")
FENCE = re.compile(r"^```.*?^```", re.M | re.S)
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.M)


def prose(text: str) -> str:
    """The text without fenced code blocks (links and headings there are not markdown)."""
    return FENCE.sub("", text)


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, markup and punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).replace("`", "").lower()
    kept = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LN")
    return kept.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading's anchor in a page (a repeated heading gets -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    for _, title in HEADING.findall(prose(text)):
        s = slug(title)
        n = seen.get(s, 0)
        seen[s] = n + 1
        out.add(s if n == 0 else f"{s}-{n}")
    return out


def broken_links(text: str, page: Path, root: Path = ROOT, expected: set[str] | None = None) -> list[str]:
    """The relative links of a markdown page whose file or section does not exist."""
    expected = EXPECTED_SOON if expected is None else expected
    bad = []
    for target in LINK.findall(prose(text)):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        rel = dest.relative_to(root.resolve()).as_posix() if dest.is_relative_to(root.resolve()) else str(dest)
        if rel in expected:
            continue
        if not dest.exists():
            bad.append(f"{target}: no file {rel}")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest.read_text(encoding="utf-8")):
            bad.append(f"{target}: no section #{anchor} in {rel}")
    return bad


def code_spans(page: Path) -> list[str]:
    """The page's inline code spans (a span may wrap a line), outside fenced blocks."""
    return [" ".join(s.split()) for s in INLINE_CODE.findall(prose(page.read_text(encoding="utf-8")))]


def test_readme_is_at_most_500_lines_with_a_contents_list() -> None:
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_README_LINES, f"README.md has {len(text.splitlines())} lines"
    sections = re.findall(r"^## (.+)$", prose(text), re.M)
    assert sections and sections[0] == "Contents", "README.md's first section must be its contents list"
    block = prose(text).split("## Contents", 1)[1].split("\n## ", 1)[0]
    listed = re.findall(r"^- \[[^\]]+\]\(#([^)]+)\)", block, re.M)
    assert listed == [slug(s) for s in sections[1:]], "the contents list must link every section, in order"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page: Path) -> None:
    assert broken_links(page.read_text(encoding="utf-8"), page) == []


def test_the_link_check_finds_missing_files_and_sections(tmp_path: Path) -> None:
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("# A\n## Two words `here`\n## Two words `here`\n")
    page = tmp_path / "README.md"
    text = ("[ok](docs/a.md#two-words-here) [again](docs/a.md#two-words-here-1) [web](https://x.org/y)\n"
            "[gone](docs/b.md) [no section](docs/a.md#three) [soon](docs/c.md) [self](#a-title)\n"
            "```\n[in code](docs/none.md)\n```\n# A title\n")
    page.write_text(text)
    bad = broken_links(text, page, tmp_path, expected={"docs/c.md"})
    assert bad == ["docs/b.md: no file docs/b.md", "docs/a.md#three: no section #three in docs/a.md"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_named_repository_paths_exist(page: Path) -> None:
    missing = []
    for span in code_spans(page):
        if re.fullmatch(r"(src|ros2_ws|test|bags|docs|\.ci)/[\w./-]*", span):
            path = ROOT / span
        elif re.fullmatch(r"voxpose_msgs/[A-Z]\w*", span):  # a message type
            path = ROOT / "src" / "voxpose_msgs" / "msg" / (span.split("/")[1] + ".msg")
        elif re.fullmatch(r"voxpose_\w+/[\w./-]*", span):  # a module path inside a package
            path = ROOT / "src" / span.split("/")[0] / span
        else:
            continue
        if not span.startswith(GENERATED) and not path.exists():
            missing.append(span)
    assert missing == []


def resolves(dotted: str) -> bool:
    """Whether `package.module.name...` names an importable module or an attribute of one."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for name in parts[cut:]:
                obj = getattr(obj, name)
        except AttributeError:
            return False
        return True
    return False


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_named_modules_and_attributes_exist(page: Path) -> None:
    names = {m.group(1) for span in code_spans(page) if (m := re.match(r"(voxpose_\w+(?:\.\w+)+)", span))}
    assert sorted(n for n in names if not resolves(n)) == []


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_named_tracker_parameters_are_declared(page: Path) -> None:
    """`tracker.label_gate`, `fit_tracker.min_coverage`, ...: a field of that group's dataclass."""
    from voxpose_common.params import param_fields
    from voxpose_tracker.factory import PARAM_GROUPS

    fields: dict[str, set[str]] = {}
    for groups in PARAM_GROUPS.values():
        for prefix, cls in groups:
            fields.setdefault(prefix, set()).update(name for name, _ in param_fields(cls))
    pattern = re.compile(rf"({'|'.join(fields)})\.(\w+)\b(?![./])")
    named = {m.groups() for span in code_spans(page) if (m := pattern.match(span))}
    assert sorted(f"{p}.{n}" for p, n in named if n not in fields[p]) == []


def _subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser | None:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and name in action.choices:
            return action.choices[name]
    return None


def command_errors(span: str) -> list[str]:
    """What is wrong with a documented `voxpose CMD ... --option` command line: an unknown command,
    sub-command, benchmark or option."""
    from voxpose_bench.cli import build_parser as bench_parser
    from voxpose_tools.cli import build_parser as tools_parser

    tokens = span.replace("\\|", "|").split()
    starts = [i for i, t in enumerate(tokens) if t == "voxpose" or t.endswith("/voxpose")]
    if not starts or starts[0] + 1 >= len(tokens):
        return []
    words = tokens[starts[0] + 1:]
    cmd, rest = words[0], words[1:]
    if not re.fullmatch(r"[a-z][a-z-]*", cmd):  # prose about voxpose (`voxpose live: error: ...`), no command line
        return []
    if cmd in ("setup", "test", "run", "exec", "help", "--help"):  # the wrapper's own; their args pass through
        return []
    if cmd == "bench":
        parser = bench_parser()
        choices = {c for a in parser._actions if a.dest == "what" for c in a.choices or ()}
        whats = rest[0].strip("[]").split("|") if rest and re.match(r"\[?[a-z]", rest[0]) else []  # WHAT: a placeholder
        errors = [f"no benchmark {w!r}" for w in whats if w not in choices]
    else:
        found = _subparser(tools_parser(), cmd)
        if found is None:
            return [f"no command {cmd!r}"]
        parser, errors = found, []
        if rest and (sub := _subparser(parser, rest[0])) is not None:
            parser = sub
    options = {m.group(1) for t in rest if (m := re.match(r"\[?(--[a-z][a-z0-9-]*)", t))}
    return errors + [f"{cmd}: no option {o}" for o in sorted(options) if o not in parser._option_string_actions]


def test_the_command_check_finds_unknown_commands_and_options() -> None:
    assert command_errors("./ros2_ws/voxpose process --bag IN --rig R --out O [--params P.yaml]") == []
    assert command_errors("voxpose bag from-videos --rig R a.mp4 --out B [--offsets o0,o1]") == []
    assert command_errors("./ros2_ws/voxpose bench carving\\|soak [--out F.md]") == []
    assert command_errors("voxpose process --bags IN") == ["process: no option --bags"]
    assert command_errors("voxpose bench tracking --minutes 3") == ["no benchmark 'tracking'"]
    assert command_errors("voxpose replay --bag IN") == ["no command 'replay'"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_documented_commands_and_options_exist(page: Path) -> None:
    lines = [line for block in FENCE.findall(page.read_text(encoding="utf-8")) for line in block.splitlines()]
    errors = {span: e for span in code_spans(page) + lines if (e := command_errors(span))}
    assert errors == {}


def test_readme_sections_named_by_the_code_exist() -> None:
    """`(README: Rig file)` in a help text or a log line names a README section."""
    titles = {t for _, t in HEADING.findall(prose(README.read_text(encoding="utf-8")))}
    named = set()
    files = [*(ROOT / "src").rglob("*.py"), ROOT / "ros2_ws" / "voxpose", *(ROOT / "ros2_ws" / "config").iterdir()]
    for f in files:
        text = f.read_text(encoding="utf-8")
        named |= set(re.findall(r"README:? \"([^\"]+)\"", text))
        named |= {m.rstrip(".") for m in re.findall(r"\(README: ([^)\"]+)\)", text)}
    assert named and sorted(named - titles) == []


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_pages_state_facts_without_session_history(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    history = re.findall(r"\bsessions? \d+|\(Before,|Tried and dropped|\bissues? \d+", text, re.I)
    assert history == []
