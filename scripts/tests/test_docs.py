"""Every file, test, function and type that README.md and docs/*.md name exists in the tree.

A doc that names `tests/ddpg.rs::resumed_run_ends_with_the_same_weights`, `train::start` or
`scripts/plot_tolerance.py` tells a reader where to look; after a rename it sends them nowhere.
This reads the docs' inline code spans, fenced blocks and link targets (no build, no binary) and
checks, by reading the sources:

- paths: a span (in a fenced block, a word) starting with `src/`, `scripts/`, `tests/`, `docs/`,
  `mjcf/`, `python/` or `.ci/` (up to `::`, a space or a placeholder); a bare `name.rs` or
  `name.py` somewhere under the tree; every relative link target, with its `#anchor` a heading
  of the target page, and a section named after a link (`[task.md](task.md), "The terrain task"`)
  a heading of that page; and every page of docs/ is linked from README.md;
- tests: `tests/X.rs::name` and `test_x.py::test_name` (a `fn`/`def` in that file), and a bare
  snake_case name of four words or more: a test, a function, a field or a JSON key, defined
  (`fn`, `def`, a field) in `src/`, `tests/`, `scripts/` or `python/`; counted as a test where the
  doc calls it one (the word "test" just before it, or a table column headed "Test");
- Rust items: `module::name` paths in spans and fenced blocks (`train::start`,
  `ddpg::Agent::episode`, `Env::reset`) and `name()` calls: the last name is defined (`fn`,
  `struct`, `enum`, a variant, a field, …) in the module the path names and, after a type
  (`Trainer::episode`), in the files that define or implement that type; `shellflip.NAME`
  (exported by the Python package, or an MCAP schema the writer names) and `script.NAME` (a
  `def`/`class` of `scripts/script.py`); a call written with its arguments (`eval::run(batch,
  name, …)`) has as many as the function.

And every table is one table: a header, its `|---|` row, and rows of as many cells (a paragraph
inside a table, or an unescaped `|` in a cell, breaks it).

Run with `-s` to see what was checked.
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

PATH_PREFIXES = ("src/", "scripts/", "tests/", "docs/", "mjcf/", "python/", ".ci/")
# Paths the tree does not hold on purpose: made by setup or by a command.
GENERATED = ("scripts/foxglove/node_modules",)
# Crates and libraries outside this repository, whose paths a doc may name.
EXTERNAL = set(
    "std core alloc clap tch nn serde serde_json mcap foxglove indicatif prost nalgebra ctrlc sha2 bindgen".split()
)
SNAKE = re.compile(r"[a-z][a-z0-9]*(?:_[a-z0-9]+)+")
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"
RUST_PATH = re.compile(rf"(?:{IDENT}::)+{IDENT}")

CODE_SPAN = re.compile(r"(?<!`)(`+)(?!`)(.+?)(?<!`)\1(?!`)")
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^(```|~~~)")


def _text_without_fences(doc: Path) -> list[tuple[int, str]]:
    """The doc's lines outside fenced code blocks, numbered from 1."""
    lines, fenced = [], False
    for number, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1):
        if FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            lines.append((number, line))
    return lines


def _fenced(doc: Path) -> list[tuple[int, str]]:
    """The lines inside fenced code blocks (commands, diagrams, example output), numbered from 1."""
    inside = {n for n, _ in _text_without_fences(doc)}
    lines = doc.read_text(encoding="utf-8").splitlines()
    return [(n, line) for n, line in enumerate(lines, 1) if n not in inside and not FENCE.match(line.strip())]


FENCED_PATH = re.compile(r"(?<![\w/.-])(?:src|scripts|tests|docs|mjcf|python|\.ci)/[\w./-]*")


def _units(doc: Path):
    """The doc outside fences as table rows (one line each) and paragraphs (lines joined by spaces,
    so that a code span may run over a line break): ([(offset in text, line number)], text)."""
    unit: list[tuple[int, str]] = []
    for number, line in [*_text_without_fences(doc), (0, "")]:
        row = line.lstrip().startswith("|")
        if unit and (not line.strip() or row or number != unit[-1][0] + 1):
            starts, text = [], ""
            for n, part in unit:
                starts.append((len(text), n))
                text += part + " "
            yield starts, text
            unit = []
        if row:
            yield [(0, number)], line
        elif line.strip():
            unit.append((number, line))


def _spans(doc: Path):
    """(line number, span text, text before it in its paragraph, table column header)."""
    header: list[str] | None = None
    last_row = -1
    for starts, text in _units(doc):
        column_of = None
        if text.lstrip().startswith("|"):
            cells = text.strip().strip("|").split("|")
            if starts[0][1] != last_row + 1:
                header = None
            last_row = starts[0][1]
            if header is None:
                header = [c.strip() for c in cells]
            elif not all(set(c.strip()) <= set("-: ") for c in cells):
                column_of = _columns(text)
        else:
            header = None
        for m in CODE_SPAN.finditer(text):
            number = max(n for offset, n in starts if offset <= m.start())
            before = text[: m.start()]
            column = None
            if column_of is not None and header is not None:
                index = column_of(m.start())
                column = header[index] if index < len(header) else None
            yield number, m.group(2).strip(), before, column


def _columns(line: str):
    """A function from a character offset of a table row to its column index (escaped pipes kept)."""
    bars = [i for i, c in enumerate(line) if c == "|" and (i == 0 or line[i - 1] != "\\")]
    first = bars[0] if bars else 0
    return lambda offset: sum(1 for b in bars if first < b < offset) if offset > first else 0


@cache
def _files(*roots: str, suffix: str) -> tuple[Path, ...]:
    found = []
    for root in roots:
        found.extend(sorted((ROOT / root).rglob(f"*{suffix}")))
    return tuple(p for p in found if "node_modules" not in p.parts)


@cache
def _read(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")


def _defines(paths, name: str) -> bool:
    """Whether a Rust or Python file among `paths` defines `name` (item, variant, field, def)."""
    return _defines_in(tuple(paths), name)


@cache
def _defines_in(paths: tuple[Path, ...], name: str) -> bool:
    n = re.escape(name)
    # A variant (`Seed,`, `Map(…)`, `Invalid {`) or a field (`pub gamma: f64`, `updates: u64`);
    # a snake_case name only as a field, so that a line calling `name(…)` does not count.
    member = r"(?:[:,({=]|$)" if name[0].isupper() else r":(?!:)"
    pattern = re.compile(
        rf"\b(?:fn|struct|enum|trait|type|const|static|mod|union|def|class)\s+{n}\b"
        rf"|macro_rules!\s*{n}\b"
        rf"|^\s*(?:pub(?:\([a-z]+\))?\s+)?{n}\s*{member}"
        rf"|[\"']{n}[\"']\s*:",
        re.M,
    )
    return any(name in _read(p) and pattern.search(_read(p)) for p in paths)


# ---- paths -------------------------------------------------------------------------------------


def _path_token(span: str) -> str | None:
    token = re.split(r"\s|::|\[|<|\{|…|\|", span, maxsplit=1)[0].rstrip(",.:;)")
    if token.startswith(PATH_PREFIXES) or token == ".ci/run":
        return token
    return None


def _path_exists(token: str) -> bool:
    if token.startswith(GENERATED):
        return True
    return (ROOT / token).exists()


def _bare_file(span: str) -> str | None:
    """`name.rs` / `name.py` / `dir/name.rs` written without a root folder."""
    if re.fullmatch(r"[a-z0-9_]+(?:/[a-z0-9_]+)*\.(?:rs|py)", span) and not span.startswith(PATH_PREFIXES):
        return span
    return None


def _bare_file_exists(name: str) -> bool:
    """A file of that name (or that tail of a path) at the top, or under the sources of its kind."""
    suffix = Path(name).suffix
    roots = ("src", "tests", "python") if suffix == ".rs" else ("scripts", "python")
    return (ROOT / name).is_file() or any(
        str(p.relative_to(ROOT)).endswith("/" + name) for p in _files(*roots, suffix=suffix)
    )


# ---- links -------------------------------------------------------------------------------------


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation but `-` and `_` dropped, spaces to `-`."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(doc: Path) -> set[str]:
    return {_slug(line.lstrip("#")) for _, line in _text_without_fences(doc) if line.startswith("#")}


def _headings(doc: Path) -> list[str]:
    return [
        re.sub(r"[`*]", "", line.lstrip("#")).strip() for _, line in _text_without_fences(doc) if line.startswith("#")
    ]


SECTION_REF = re.compile(r"(?:\]\(([\w./-]+\.md)(?:#[\w-]*)?\)|`((?:docs/)?[\w-]+\.md)`),? \"([^\"]+)\"")


def _section_refs(doc: Path):
    """(line, page, title) of each `[page](page.md), "Section"` a doc writes."""
    for starts, text in _units(doc):
        for m in SECTION_REF.finditer(text):
            number = max(n for offset, n in starts if offset <= m.start())
            page = m.group(1) or m.group(2)
            target = ROOT / page if page.startswith("docs/") else doc.parent / page
            yield number, target, m.group(3)


def _links(doc: Path):
    for number, line in _text_without_fences(doc):
        for m in LINK.finditer(line):
            target = m.group(1)
            if re.match(r"[a-z]+:", target):
                continue
            yield number, target


# ---- names -------------------------------------------------------------------------------------


def _called_a_test(before: str, column: str | None) -> bool:
    """Whether a name is in a table's "Test" column, or follows "test"/"tested" in its sentence."""
    if column is not None:
        return column.strip().lower() == "test"
    words = CODE_SPAN.sub("`…`", before)[-200:]  # prose only: a `.` inside a span ends no sentence
    return re.search(r"\btest(?:ed|s)?\b[^.;]*$", words, re.I) is not None


def _test_file_named(before: str) -> Path | None:
    """The test file (`tests/X.rs`, `test_x.py`) named in the same table cell or sentence, before."""
    cell = re.split(r"(?<!\\)\||\.\s", CODE_SPAN.sub(lambda m: m.group(0).replace(". ", "  "), before))[-1]
    files = re.findall(r"`((?:scripts/)?tests/[\w/]+\.(?:rs|py)|test_\w+\.py)(?:::\w+)?`", cell)
    if not files:
        return None
    name = files[-1]
    path = ROOT / name if "/" in name else ROOT / "scripts" / "tests" / name
    return path if path.is_file() else None


def _test_defined(name: str) -> bool:
    return _defines(_files("src", "tests", suffix=".rs"), name) or _defines(
        _files("scripts", "python", suffix=".py"), name
    )


@cache
def _module_dir(segments: tuple[str, ...]) -> tuple[list[Path], int]:
    """The files of the longest module path `segments` starts with under src/, and its length."""
    base, used = ROOT / "src", 0
    files: list[Path] = []
    for seg in segments:
        if (base / seg).is_dir():
            # A folder module, with its `seg.rs` beside it if it is written that way.
            own = [base / f"{seg}.rs"] if (base / f"{seg}.rs").is_file() else []
            base, used = base / seg, used + 1
            files = own + sorted(base.rglob("*.rs"))
        elif (base / f"{seg}.rs").is_file():
            files, used = [base / f"{seg}.rs"], used + 1
            break
        else:
            break
    return files, used


def _rust_files(path: str) -> list[Path] | None:
    """The sources that must define the last name of `path`; None when the path is a module."""
    segments = [s for s in path.split("::") if s]
    if segments[0] in ("crate", "shellflip"):
        segments = segments[1:]
    files, used = _module_dir(tuple(segments))
    if used == len(segments):
        return None
    if used == 0 or segments[used][0].isupper():
        # `Env::reset`, `eval::Batch`, `lqr::dare`: a type (the files that define it or have an
        # `impl` of it, in the module named if any) or a nested module (its file).
        files = files or list(_files("src", "python/src", suffix=".rs"))
        first = segments[used]
        if first[0].isupper():
            owner = re.compile(rf"\b(?:struct|enum|trait|type|union)\s+{first}\b|\bimpl\b[^{{;]*\b{first}\b")
            files = [p for p in files if first in _read(p) and owner.search(_read(p))]
        else:
            files = [p for p in files if p.stem == first or p.parent.name == first] or files
    return files


def _rust_item_exists(path: str) -> bool:
    files = _rust_files(path)
    return files is None or _defines(files, path.split("::")[-1])


def _top_level_parts(text: str) -> list[str]:
    """`text` split at the commas outside brackets, empty parts dropped."""
    parts, depth, current = [], 0, ""
    for c in text:
        depth += c in "([{<"
        depth -= c in ")]}>"
        if c == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += c
    return [p.strip() for p in [*parts, current] if p.strip()]


def _arities(files, name: str) -> set[int]:
    """The parameter counts (without `self`) of every `fn name(…)` in `files`."""
    found = set()
    for p in files:
        text = _read(p)
        for m in re.finditer(rf"\bfn\s+{re.escape(name)}\s*(?:<[^>]*>)?\(", text):
            depth, i = 1, m.end()
            while depth and i < len(text):
                depth += text[i] == "("
                depth -= text[i] == ")"
                i += 1
            params = [
                q
                for q in _top_level_parts(text[m.end() : i - 1])
                if not re.fullmatch(r"&?(?:'\w+\s+)?(?:mut\s+)?self", q)
            ]
            found.add(len(params))
    return found


def _call_arity_matches(path: str, args: str) -> bool:
    """Whether `path(args)`, as a doc writes the call, has as many arguments as the function."""
    files = _rust_files(path)
    arities = _arities(files or [], path.split("::")[-1])
    return not arities or len(_top_level_parts(args)) in arities


def _rust_paths(span: str):
    """The `a::b::c` paths of a span or line, but those of other crates (`std::…`, `clap::…`)."""
    for m in RUST_PATH.finditer(span):
        path = m.group(0)
        first = path.split("::")[0]
        if first in EXTERNAL:
            continue
        yield path


def _python_name(span: str) -> tuple[str, str] | None:
    """`shellflip.NAME…` (the Python module) or `script.NAME…` (a module of scripts/)."""
    m = re.match(rf"({IDENT})\.({IDENT})\b", span)
    if not m or re.fullmatch(r"\w+\.(?:json|md|png|gif|mp4|mcap|npz|onnx|py|log|txt)", span):
        return None  # a file name
    if m.group(1) == "shellflip" or (ROOT / "scripts" / f"{m.group(1)}.py").is_file():
        return m.group(1), m.group(2)
    return None


def _python_name_exists(module: str, name: str) -> bool:
    if module == "shellflip":
        # What the package exports, or an MCAP schema or record of that name (`shellflip.State`).
        exported = re.search(r"__all__ = \[(.*?)\]", _read(ROOT / "python/shellflip/__init__.py"), re.S)
        names = set(re.findall(r'"(\w+)"', exported.group(1))) if exported else set()
        written = any(f'"shellflip.{name}"' in _read(p) for p in _files("src", suffix=".rs"))
        return name in names or written
    return _defines([ROOT / "scripts" / f"{module}.py"], name)


def _call(span: str) -> str | None:
    m = re.fullmatch(rf"({IDENT}(?:::{IDENT})*)\(\)", span)
    return m.group(1) if m else None


# ---- the collection ----------------------------------------------------------------------------


def _tables(doc: Path):
    """(first line, problem or None) of each table: a header, a `|---|` row, rows of as many cells."""

    def is_row(line: str) -> bool:
        return line.lstrip().startswith("|") and line.rstrip().endswith("|")

    block: list[tuple[int, str]] = []
    for number, line in [*_text_without_fences(doc), (0, "")]:
        if is_row(line) and (not block or number == block[-1][0] + 1):
            block.append((number, line))
            continue
        if block:
            cells = [len(re.findall(r"(?<!\\)\|", row)) for _, row in block]
            separator = len(block) > 1 and re.fullmatch(r"[\s|:-]+", block[1][1]) is not None
            bad = [n for (n, _), c in zip(block, cells) if c != cells[0]]
            problem = None
            if not separator:
                problem = "no |---| row under the first row (a table cut by a paragraph?)"
            elif bad:
                problem = f"rows {bad} have another number of cells than the header (an unescaped |?)"
            yield block[0][0], problem
        block = [(number, line)] if is_row(line) else []


@cache
def _collect():
    """Every name the docs give, by kind, as (where, name) checked and "where: name" missing."""
    checked = {"paths": [], "links": [], "tests": [], "items": [], "tables": []}
    missing = {"paths": [], "links": [], "tests": [], "items": [], "tables": []}

    def check(kind, where, name, ok):
        checked[kind].append((where, name))
        if not ok:
            missing[kind].append(f"{where}: `{name}`")

    for doc in DOCS:
        rel = doc.relative_to(ROOT)
        for number, span, before, column in _spans(doc):
            where = f"{rel}:{number}"
            token = _path_token(span)
            if token:
                check("paths", where, token, _path_exists(token))
                test = re.fullmatch(r"((?:tests|scripts/tests)/[\w/]+\.(?:rs|py))::(\w+)", span)
                if test and (ROOT / test.group(1)).exists():
                    check("tests", where, span, _defines([ROOT / test.group(1)], test.group(2)))
                continue
            bare = _bare_file(span)
            if bare:
                check("paths", where, bare, _bare_file_exists(bare))
                continue
            py_test = re.fullmatch(r"(test_\w+\.py)::(test_\w+)", span)
            if py_test:
                file = ROOT / "scripts" / "tests" / py_test.group(1)
                check("tests", where, span, file.exists() and _defines([file], py_test.group(2)))
                continue
            if SNAKE.fullmatch(span) and span.count("_") >= 3:
                # A long snake_case name is a test, a function, a field or a key: defined somewhere,
                # and in the test file its sentence (or table cell) names, if it names one.
                kind = "tests" if _called_a_test(before, column) else "items"
                file = _test_file_named(before)
                ok = _defines([file], span) if file else _test_defined(span)
                check(kind, where, f"{file.relative_to(ROOT)}: {span}" if file else span, ok)
                continue
            python = _python_name(span)
            if python:
                check("items", where, ".".join(python), _python_name_exists(*python))
                continue
            call = _call(span)
            if call and "::" not in call:
                if SNAKE.fullmatch(call) or re.fullmatch(r"[a-z]+", call):
                    check("items", where, call + "()", _test_defined(call))
                continue
            for path in _rust_paths(span):
                check("items", where, path, _rust_item_exists(path))
            written = re.fullmatch(rf"((?:{IDENT}::)+{IDENT})\((.*)\)", span)
            if written and _rust_item_exists(written.group(1)):
                check("items", where, span, _call_arity_matches(written.group(1), written.group(2)))
        for number, line in _fenced(doc):
            where = f"{rel}:{number}"
            for m in FENCED_PATH.finditer(line):
                token = m.group(0).rstrip(".,")
                check("paths", where, token, _path_exists(token))
            for path in _rust_paths(line):
                check("items", where, path, _rust_item_exists(path))
        for number, target, title in _section_refs(doc):
            ok = target.exists() and any(h.startswith(title) for h in _headings(target))
            check("links", f"{rel}:{number}", f'{target.name}, "{title}"', ok)
        for number, problem in _tables(doc):
            check("tables", f"{rel}:{number}", problem or "table", problem is None)
        for number, target in _links(doc):
            where = f"{rel}:{number}"
            file, _, anchor = target.partition("#")
            dest = (doc.parent / file).resolve() if file else doc
            ok = dest.exists() and (not anchor or dest.suffix != ".md" or anchor in _anchors(dest))
            check("links", where, target, ok)
    readme = {target.partition("#")[0] for _, target in _links(ROOT / "README.md")}
    for doc in DOCS[1:]:
        page = str(doc.relative_to(ROOT))
        check("links", "README.md", f"a link to {page}", page in readme)
    return checked, missing


def _report(kind: str, what: str) -> str:
    checked, missing = _collect()
    names = {name for _, name in checked[kind]}
    line = f"{len(checked[kind])} {what} in {len(DOCS)} docs ({len(names)} distinct)"
    print(f"\n{kind}: {line}; missing: {len(missing[kind])}")
    assert not missing[kind], f"{line}; these do not exist:\n" + "\n".join(missing[kind])
    return line


def test_every_path_a_doc_names_exists():
    _report("paths", "repository paths named")


def test_every_link_between_docs_resolves():
    _report("links", "relative links")


def test_every_test_a_doc_names_exists():
    _report("tests", "test names named")


def test_every_rust_item_a_doc_names_exists():
    _report("items", "module paths and calls named")


def test_every_table_is_whole():
    _report("tables", "tables checked")
