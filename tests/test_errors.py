"""The one error hierarchy: every exception class the product defines is an MtspError (so `main`
can report it in one line with its exit status), and `main` is where errors become exit statuses."""
from __future__ import annotations

import argparse
import importlib
import inspect
import pkgutil

import pytest

import mtsp_mav
from mtsp_mav.app import cli
from mtsp_mav.core.errors import InputError, MtspError, OperationError


def _product_exceptions() -> dict[str, type]:
    found = {}
    for info in pkgutil.walk_packages(mtsp_mav.__path__, "mtsp_mav."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if inspect.isclass(obj) and issubclass(obj, BaseException) and obj.__module__ == info.name:
                found[f"{info.name}.{name}"] = obj
    return found


def test_every_error_the_product_defines_is_in_the_hierarchy() -> None:
    found = _product_exceptions()
    assert len(found) > 15, sorted(found)   # (the walk reached the layers)
    assert sorted(n for n, c in found.items() if not issubclass(c, MtspError)) == []
    branches = {n: (issubclass(c, InputError), issubclass(c, OperationError)) for n, c in found.items()
                if c not in (MtspError, InputError, OperationError)}
    assert sorted(n for n, (i, o) in branches.items() if i == o) == [], "each error is input or operation"


def test_link_and_vehicle_errors_are_operation_errors_and_bad_files_input_errors() -> None:
    from mtsp_mav.adapters.journal import JournalError
    from mtsp_mav.adapters.link.connection import LinkError
    from mtsp_mav.adapters.link.mission_client import MissionTimeout
    from mtsp_mav.core.scenario import ScenarioError
    from mtsp_mav.core.text import InputFileError
    assert issubclass(LinkError, OperationError) and issubclass(LinkError, OSError)
    assert issubclass(MissionTimeout, OperationError) and issubclass(MissionTimeout, TimeoutError)
    for cls in (ScenarioError, InputFileError, JournalError):
        assert issubclass(cls, InputError) and issubclass(cls, ValueError)


@pytest.mark.parametrize("error", [OperationError("vehicle 3: no answer\n(retried 5 times)"),
                                   InputError("scenario.yaml: targets[0].speed: must be positive")])
def test_main_reports_an_error_in_one_line_with_its_exit_status(monkeypatch, capsys, error) -> None:
    def raising(_args: argparse.Namespace) -> int:
        raise error

    parser = argparse.ArgumentParser()
    parser.set_defaults(func=raising)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    assert cli.main([]) == error.exit_status == 2
    err = capsys.readouterr().err
    assert err == f"mtsp-mav: error: {str(error).splitlines()[0]}\n"
