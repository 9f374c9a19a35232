"""The layout's rules, read from the source with `ast` (tests/import_graph.py): no import cycle in
the product; the layers point one way (`core` pure, `adapters` around it, `app` on top), and
core does no I/O of its own and reads no clock; the product never imports its test doubles, and the mocks (an
independent implementation of the vehicle side) never borrow the product's link, mission or
upload code. The checker itself is shown to catch a cycle and a clock in core, lazy imports included."""
from __future__ import annotations

import ast
from pathlib import Path

from import_graph import cycles, graph, module_files

ROOT = Path(__file__).resolve().parents[1]
EDGES = graph(ROOT, ("mtsp_mav", "sitl_mocks"))
# what the mocks may take from the product: scenario values and geodesy, nothing that talks MAVLink
MOCKS_MAY_USE = {"mtsp_mav.core.scenario", "mtsp_mav.core.geodesy", "mtsp_mav.core.errors", "mtsp_mav.adapters.files"}
LAYERS = ("core", "adapters", "app")   # each may import only itself and the layers before it
# what core may not touch: event loops, sockets, processes, signals, threads, the file system, and the
# clock (planners ask a stop rule, core/stop.py, that the shell makes)
CORE_FORBIDS = {"asyncio", "socket", "selectors", "subprocess", "signal", "threading", "multiprocessing",
                "tempfile", "shutil", "os", "pathlib", "time"}
# the one exception, named: the MILP's solver back-end (HiGHS's stdout banner, CBC's bound read from
# its log file) does its own process I/O inside the planner that calls it
CORE_IO_ALLOWED = {"mtsp_mav.core.planners.milp": {"os", "tempfile", "open"}}


def _product(name: str) -> bool:
    return name == "mtsp_mav" or name.startswith("mtsp_mav.")


def test_the_product_has_no_import_cycle() -> None:
    product = {m: {x for x in deps if _product(x)} for m, deps in EDGES.items() if _product(m)}
    assert cycles(product) == []


def _layer(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "mtsp_mav" and parts[1] in LAYERS else None


def test_every_product_module_is_in_a_layer() -> None:
    loose = sorted(m for m in EDGES if _product(m) and _layer(m) is None and m not in ("mtsp_mav", "mtsp_mav.__main__"))
    assert loose == []


def test_the_layers_point_one_way() -> None:
    offenders = {m: sorted(x for x in deps if _product(x) and _layer(x) is not None
                           and LAYERS.index(_layer(x)) > LAYERS.index(_layer(m)))
                 for m, deps in EDGES.items() if _layer(m) is not None}
    assert {m: d for m, d in offenders.items() if d} == {}


def _core_io(edges: dict[str, set[str]]) -> dict[str, list[str]]:
    """Core modules and what they import of CORE_FORBIDS (beyond their named exception)."""
    offenders = {m: sorted(x for x in deps if x.split(".")[0] in CORE_FORBIDS - CORE_IO_ALLOWED.get(m, set()))
                 for m, deps in edges.items() if _layer(m) == "core"}
    return {m: d for m, d in offenders.items() if d}


def test_core_does_no_io_of_its_own() -> None:
    assert _core_io(EDGES) == {}


def test_core_neither_prints_nor_opens_files() -> None:
    offenders = {}
    for name, path in module_files(ROOT, "mtsp_mav").items():
        if _layer(name) == "core":
            calls = {n.func.id for n in ast.walk(ast.parse(path.read_text()))
                     if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in ("print", "open", "input")}
            offenders[name] = sorted(calls - CORE_IO_ALLOWED.get(name, set()))
    assert {m: c for m, c in offenders.items() if c} == {}


def test_the_product_never_imports_the_mocks() -> None:
    offenders = {m: sorted(x for x in deps if x.split(".")[0] == "sitl_mocks")
                 for m, deps in EDGES.items() if _product(m)}
    assert {m: d for m, d in offenders.items() if d} == {}


def test_the_mocks_use_only_scenario_values_from_the_product() -> None:
    offenders = {m: sorted(x for x in deps if _product(x) and x not in MOCKS_MAY_USE)
                 for m, deps in EDGES.items() if m.split(".")[0] == "sitl_mocks"}
    assert {m: d for m, d in offenders.items() if d} == {}


def test_the_checker_finds_a_cycle_through_a_lazy_import(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .sub.b import thing\n")
    (pkg / "sub" / "b.py").write_text("def thing():\n    from ..a import other\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import x\n")
    edges = graph(tmp_path, ("pkg",))
    assert cycles(edges) == [["pkg.a", "pkg.sub.b"]]
    assert "pkg.a" not in edges["pkg.c"], "imports for type checkers only are not dependencies"


def test_the_checker_finds_a_clock_in_core(tmp_path: Path) -> None:
    core = tmp_path / "mtsp_mav" / "core"
    core.mkdir(parents=True)
    for init in (tmp_path / "mtsp_mav" / "__init__.py", core / "__init__.py"):
        init.write_text("")
    (core / "eager.py").write_text("import time\n")
    (core / "lazy.py").write_text("def now():\n    from time import perf_counter\n    return perf_counter()\n")
    (core / "pure.py").write_text("import math\n")
    assert _core_io(graph(tmp_path, ("mtsp_mav",))) == {"mtsp_mav.core.eager": ["time"], "mtsp_mav.core.lazy": ["time"]}
