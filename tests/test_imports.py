"""The import structure, read from the source with ``ast`` (every import
statement, also those inside functions and under ``TYPE_CHECKING``):

* ground_station/ imports nothing of hil/; covwire/ nothing of either;
  herd/ (Chapter 7) nothing of hil/, ground_station/ or covwire/;
* a hil sub-package imports only from itself and the sub-packages before
  it in ``hil.LOOP``, never from one after it or from a program;
* every module of hil/ is in a sub-package of ``hil.LOOP`` or is one of
  ``hil.PROGRAMS``; and no chain of imports among hil modules comes back
  to where it started.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

import hil

REPO = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _sources(package: str) -> list[Path]:
    return sorted((REPO / package).rglob("*.py"))


def _imports(path: Path) -> Iterator[tuple[int, str]]:
    """(line, dotted name) of everything ``path`` imports; ``from a import b``
    yields ``a.b`` when that is a module or package of the repository, else
    ``a``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    here = _module_name(path).split(".")
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here if is_pkg else here[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join([*base, *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            for alias in node.names:
                full = f"{mod}.{alias.name}"
                rel = Path(*full.split("."))
                if (REPO / rel.with_suffix(".py")).is_file() or (REPO / rel).is_dir():
                    yield node.lineno, full
                else:
                    yield node.lineno, mod


def _top(name: str) -> str:
    return name.split(".")[0]


def _where(path: Path) -> str:
    return f"{path.relative_to(REPO)}"


def test_ground_station_imports_no_harness() -> None:
    bad = [f"{_where(p)}:{ln}: {name}" for p in _sources("ground_station")
           for ln, name in _imports(p) if _top(name) == "hil"]
    assert not bad, "ground_station imports hil (use covwire):\n" + "\n".join(bad)


def test_covwire_imports_neither_harness_nor_console() -> None:
    bad = [f"{_where(p)}:{ln}: {name}" for p in _sources("covwire")
           for ln, name in _imports(p) if _top(name) in ("hil", "ground_station")]
    assert not bad, "\n".join(bad)


def test_herd_imports_no_other_room() -> None:
    bad = [f"{_where(p)}:{ln}: {name}" for p in _sources("herd")
           for ln, name in _imports(p) if _top(name) in ("hil", "ground_station", "covwire")]
    assert not bad, "\n".join(bad)


def _stage(name: str) -> str | None:
    """The hil sub-package of a dotted hil name (None: the hil package itself)."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_hil_module_has_a_place_in_the_loop() -> None:
    packages = {p.name for p in (REPO / "hil").iterdir()
                if p.is_dir() and (p / "__init__.py").is_file()}
    assert packages == set(hil.LOOP), "hil.LOOP and hil/'s sub-packages differ"
    programs = {p.stem for p in (REPO / "hil").glob("*.py") if p.stem != "__init__"}
    assert programs == set(hil.PROGRAMS)
    assert len(set(hil.LOOP)) == len(hil.LOOP)


@pytest.mark.parametrize("stage", hil.LOOP)
def test_sub_package_imports_nothing_later_in_the_loop(stage: str) -> None:
    rank = {s: k for k, s in enumerate(hil.LOOP)}
    bad: list[str] = []
    for p in _sources(f"hil/{stage}"):
        for ln, name in _imports(p):
            if _top(name) == "ground_station":
                bad.append(f"{_where(p)}:{ln}: {name} (the console)")
            if _top(name) != "hil":
                continue
            other = _stage(name)
            if other is None:
                continue  # `import hil` (LOOP itself)
            if other in hil.PROGRAMS:
                bad.append(f"{_where(p)}:{ln}: {name} (a program)")
            elif other not in rank:
                bad.append(f"{_where(p)}:{ln}: {name} (not in hil.LOOP)")
            elif rank[other] > rank[stage]:
                bad.append(f"{_where(p)}:{ln}: {name} ({other} comes after {stage})")
    assert not bad, "imports against the loop order:\n" + "\n".join(bad)


def _module_of(name: str) -> str | None:
    """The hil module (file) a dotted name lands in, or None."""
    parts = name.split(".")
    while parts:
        rel = Path(*parts)
        if (REPO / rel.with_suffix(".py")).is_file():
            return ".".join(parts)
        if (REPO / rel / "__init__.py").is_file():
            return ".".join(parts)
        parts.pop()
    return None


def test_no_import_cycles_in_hil() -> None:
    graph: dict[str, set[str]] = {}
    for p in _sources("hil"):
        me = _module_name(p)
        deps = graph.setdefault(me, set())
        for _, name in _imports(p):
            if _top(name) != "hil":
                continue
            target = _module_of(name)
            if target is not None and target not in (me, "hil"):
                deps.add(target)
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycle = [*path[path.index(d):], d]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
