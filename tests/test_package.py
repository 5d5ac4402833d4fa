"""The package's surface: the stub matches the extension, __all__ is importable."""

import ast
from pathlib import Path

import hinfpi
from hinfpi import _native


def test_stub_lists_every_native_function():
    stub = Path(hinfpi.__file__).with_name("_native.pyi")
    body = ast.parse(stub.read_text()).body
    defs = {n.name: n for n in body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    real = {n for n in dir(_native) if not n.startswith("_") and callable(getattr(_native, n))}
    assert set(defs) == real
    for cls in (n for n in defs.values() if isinstance(n, ast.ClassDef)):
        stubbed = {m.name for m in cls.body if isinstance(m, ast.FunctionDef)}
        public = {m for m in dir(getattr(_native, cls.name)) if not m.startswith("_")}
        assert stubbed - {"__init__"} == public


def test_public_names_exist_and_are_typed():
    for name in hinfpi.__all__:
        assert hasattr(hinfpi, name), name
    assert Path(hinfpi.__file__).with_name("py.typed").is_file()


def test_core_errors_arrive_as_hinfpi_errors():
    # A sampling request the core itself rejects (start after stop).
    import numpy as np
    import pytest

    from hinfpi.errors import ArgumentError

    with pytest.raises(ArgumentError, match="omega"):
        core = _native.CorePlant(np.ones(1), np.ones(2), 0.0)
        core.crb(("line", 0.0), (2.0, 1.0), (0, 1, 0, 1), 1e-3, 10)


def test_every_imported_package_is_a_declared_dependency():
    import re
    import sys

    import pytest

    tomllib = pytest.importorskip("tomllib")
    root = Path(__file__).resolve().parents[1]
    deps = tomllib.loads((root / "pyproject.toml").read_text())["project"]["dependencies"]
    floors = {
        m["name"]: m["floor"]
        for m in (re.match(r"(?P<name>[\w.-]+)\s*>=\s*(?P<floor>[\d.]+)", d) for d in deps)
        if m
    }
    assert len(floors) == len(deps), deps  # every dependency has a floor
    imported, sources = set(), ""
    for path in Path(hinfpi.__file__).parent.glob("*.py"):
        sources += path.read_text()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                imported.add(node.module.split(".")[0])
    third_party = imported - set(sys.stdlib_module_names) - {"hinfpi", "__future__"}
    assert third_party <= set(floors), third_party - set(floors)
    if "np.trapezoid" in sources:  # new in NumPy 2.0
        assert int(floors["numpy"].split(".")[0]) >= 2


def test_version_is_written_once_in_cargo_and_reaches_the_metadata():
    from importlib.metadata import version

    import pytest

    tomllib = pytest.importorskip("tomllib")
    root = Path(__file__).resolve().parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    cargo = tomllib.loads((root / "Cargo.toml").read_text())["package"]
    assert "version" not in project and "version" in project["dynamic"]
    assert hinfpi.__version__ == cargo["version"] == version("hinfpi")
    # What a package index shows: licence file, links, classifiers, keywords.
    assert (root / project["license-files"][0]).is_file()
    assert project["urls"] and project["classifiers"] and project["keywords"]


def _parallel_work(_: object) -> tuple[float, float, int]:
    """Work large enough for the core's threads: a sweep, a time sweep and a
    membership array on the CSTR."""
    import numpy as np

    p = hinfpi.examples.cstr()
    kp, ki = np.linspace(0.5, 3.0, 80), np.linspace(0.01, 0.2, 80)
    s = hinfpi.sweep(p, kp, ki)
    t = hinfpi.time_sweep(p, kp[::2], ki[::2])
    c = hinfpi.contains(p, *np.meshgrid(kp, ki))
    settled = np.where(t.stable, t.settling_time, 0.0)
    return float(np.min(np.where(s.admissible, s.J, np.inf))), float(settled.sum()), int(c.sum())


def test_a_forked_child_computes_after_its_parent_did():
    # multiprocessing forks by default on Linux before Python 3.14: a child
    # of a process that had used the core's threads waited for them forever.
    import multiprocessing

    import pytest

    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork on this platform")
    here = _parallel_work(None)
    with multiprocessing.get_context("fork").Pool(2) as pool:
        there = pool.map_async(_parallel_work, [0, 1]).get(timeout=120)
    assert there == [here, here]
