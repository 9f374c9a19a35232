"""The layout's rules, read from the source with `ast` (tests/import_graph.py): no import cycle in
the product, the product never imports its test doubles, and the mocks (an independent
implementation of the vehicle side) never borrow the product's link, mission or upload code.
The checker itself is shown to catch a cycle, lazy imports included."""
from __future__ import annotations

from pathlib import Path

from import_graph import cycles, graph

ROOT = Path(__file__).resolve().parents[1]
EDGES = graph(ROOT, ("mtsp_mav", "sitl_mocks"))
# what the mocks may take from the product: scenario values and geodesy, nothing that talks MAVLink
MOCKS_MAY_USE = {"mtsp_mav.scenario", "mtsp_mav.geodesy", "mtsp_mav.errors"}


def _product(name: str) -> bool:
    return name == "mtsp_mav" or name.startswith("mtsp_mav.")


def test_the_product_has_no_import_cycle() -> None:
    product = {m: {x for x in deps if _product(x)} for m, deps in EDGES.items() if _product(m)}
    assert cycles(product) == []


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
