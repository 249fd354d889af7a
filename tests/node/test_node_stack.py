"""Worst-case stack of the node programs on Cortex-M3 fits their stack region.

The node sources are compiled exactly as mk/node.mk and mk/quad.mk compile
them for Cortex-M3, plus -fcallgraph-info=su; the deepest path of the call
graph from main (frame sizes from -fstack-usage) must leave room for the
libgcc helpers it reaches, one exception frame and a margin inside the
linker script's 1,536-byte stack.  No recursion (an acyclic graph) is part of it.
"""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from tests.firmware.build_helpers import REPO, describe, make, require_tool, run
from tools.bench import deepest_path, load_call_graph

STACK_REGION = 1536  # firmware/targets/cortex-m3/mps2_an385.ld
# libgcc 64-bit division (__aeabi_uldivmod 16 + __udivmoddi4 32, measured from
# the linked image by tools/bench.py) and an interrupt's stacked frame with
# its handler (8 words + a small handler frame)
RESERVE = 48 + 96

# program -> (make variable with its Cortex-M3 flags, make variable with its
# sources, bytes of the stack region that must stay unused on the deepest path)
PROGRAMS = {
    "swarmbot": ("NODE_CM3_CFLAGS", "NODE_ALL_SRC", 256),
    "quad": ("QUAD_CM3_CFLAGS", "QUAD_ALL_SRC", 192),
}


def make_var(name: str) -> list[str]:
    proc = run(["make", "-s", "--no-print-directory", "--eval", "print-%: ; @echo $($*)",
                f"print-{name}"])
    assert proc.returncode == 0, describe(proc)
    return shlex.split(proc.stdout.strip())


def deepest_stack(program: str, tmp_path: Path, root: str = "main") -> tuple[int, list[str]]:
    """The deepest path of a node program's Cortex-M3 call graph from
    ``root`` (main; cm3_reset for everything the stack holds from reset):
    its bytes (frames from -fstack-usage) and the functions on it."""
    gcc = require_tool("arm-none-eabi-gcc")
    proc = make("protocol")
    assert proc.returncode == 0, describe(proc)
    flags_var, sources_var, _ = PROGRAMS[program]
    flags = make_var(flags_var)
    sources = make_var(sources_var)
    assert any(src.endswith("_main.c") for src in sources)
    assert "-fstack-usage" in flags
    for src in [*sources, *make_var("CM3_HAL_SRC")]:
        obj = tmp_path / (Path(src).stem + ".o")
        p = run([gcc, *flags, "-fcallgraph-info=su", "-c", str(REPO / src), "-o", str(obj)])
        assert p.returncode == 0, describe(p)
    nodes = load_call_graph(tmp_path)
    roots = [k for k, v in nodes.items() if v.name == root]
    assert len(roots) == 1
    depth, path, _ = deepest_path(nodes, roots[0])
    return depth, path


@pytest.mark.parametrize("program", sorted(PROGRAMS))
def test_worst_case_stack_fits(program: str, tmp_path: Path) -> None:
    depth, path = deepest_stack(program, tmp_path)
    margin = PROGRAMS[program][2]
    assert depth + RESERVE + margin <= STACK_REGION, (
        f"{program}: {depth} B deepest ({' -> '.join(path)}) + {RESERVE} B reserve "
        f"+ {margin} B margin > {STACK_REGION} B stack"
    )


def test_call_graph_keeps_a_clone_apart_from_its_function(tmp_path: Path) -> None:
    """gcc's partial-inlining clone (f.part.0) shares its function's source
    location: each gets its own frame from the .su file (the .su line names
    the function after the location)."""
    (tmp_path / "a.ci").write_text(
        'node: { title: "a.c:f.part.0" label: "f.part.0\\na.c:3:5\\n440 bytes (static)" }\n'
        'node: { title: "a.c:f" label: "f\\na.c:3:5\\n8 bytes (static)" }\n'
        'edge: { sourcename: "a.c:f" targetname: "a.c:f.part.0" label: "a.c:4:1" }\n')
    (tmp_path / "a.su").write_text("a.c:3:5:f.part.0\t440\tstatic\na.c:3:5:f\t8\tstatic\n")
    nodes = load_call_graph(tmp_path)
    assert (nodes["a.c:f.part.0"].frame, nodes["a.c:f"].frame) == (440, 8)
    depth, path, _ = deepest_path(nodes, "a.c:f")
    assert depth == 448 and path == ["a.c:f", "a.c:f.part.0"]
