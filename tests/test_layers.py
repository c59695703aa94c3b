"""The core's layers import downwards only, and no core module imports ROS.

The layers, bottom to top (README "Layout"): the shared basics (units, optional extras, atomic
outputs, version), ``gearbox`` (transmission data, geometry, lubricant, validity contract),
``physics`` (contact, EHL, friction, bearings, drag), ``losses`` (loss models and their
registry), ``evaluation`` (exact solver, loss tables, evaluators), the facade ``chain``, then
``analysis`` (calibration, validation, plots, exports, health) and ``cli``. The imports are read
from the source (ast), so a lazy import inside a function counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[1] / "gearloss_core"

#: rank of each layer: a module may import its own layer and those below it
LAYERS = {"_version": 0, "units": 0, "extras": 0, "outputs": 0,
          "gearbox": 1, "physics": 2, "losses": 3, "evaluation": 4, "chain": 5,
          "analysis": 6, "cli": 7, "__init__": 8}


def _layer(module: str) -> str:
    """Layer of a dotted module name below gearloss_core ("" is the package itself; a name
    imported from it, e.g. ``load_transmission``, counts as the package's ``__init__``)."""
    head = module.split(".")[0] if module else "__init__"
    return head if head in LAYERS else "__init__"


def _package_of(path: Path) -> list[str]:
    """Package parts of a core file below gearloss_core ([] for a top-level module)."""
    return list(path.relative_to(CORE).parts[:-1])


def _imports(source: str, package: list[str]) -> list[tuple[int, str]]:
    """(line, dotted module below gearloss_core) of every gearloss_core import in a source
    whose package below gearloss_core is ``package``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
            elif node.module and node.module.split(".")[0] == "gearloss_core":
                base = []
                module = node.module.partition(".")[2]
                if module:
                    out.append((node.lineno, module))
                else:  # from gearloss_core import x: x is a module or a name of the package
                    out += [(node.lineno, a.name) for a in node.names]
                continue
            else:
                continue
            if node.module:
                out.append((node.lineno, ".".join(base + node.module.split("."))))
            else:  # from . import x: x is a module of that package
                out += [(node.lineno, ".".join(base + [a.name])) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name.partition(".")[2]) for a in node.names
                    if a.name.split(".")[0] == "gearloss_core"]
    return sorted(out)


MODULES = sorted(p for p in CORE.rglob("*.py"))


def test_every_module_is_in_a_known_layer():
    unknown = sorted(str(p.relative_to(CORE)) for p in MODULES
                     if p.relative_to(CORE).with_suffix("").parts[0] not in LAYERS)
    assert not unknown, f"modules outside the known layers: {unknown}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(CORE)))
def test_imports_point_down(path):
    own = _layer(".".join(path.relative_to(CORE).with_suffix("").parts))
    up = [f"line {line}: {mod}" for line, mod in _imports(path.read_text(), _package_of(path))
          if LAYERS[_layer(mod)] > LAYERS[own]]
    assert not up, f"{path.relative_to(CORE)} ({own}) imports from a higher layer: {up}"


def test_the_reader_resolves_relative_and_absolute_imports():
    """Positive control of the import reader on a made-up module of the gearbox layer."""
    source = ("from .geometry import x\nfrom ..evaluation import powerflow\n"
              "from .. import cli\nfrom . import lubricant as lub\n"
              "def f():\n    from gearloss_core.chain import TransmissionModel\n"
              "import gearloss_core.analysis.plots\n")
    mods = [m for _, m in _imports(source, ["gearbox"])]
    assert mods == ["gearbox.geometry", "evaluation", "cli", "gearbox.lubricant",
                    "chain", "analysis.plots"]
    assert [LAYERS[_layer(m)] > LAYERS["gearbox"] for m in mods] == [False, True, True, False,
                                                                    True, True]


def test_core_never_imports_ros():
    for path in MODULES:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split(".")[0] in ("rclpy", "gearloss_ros", "gearloss_msgs")
                           for n in names), f"{path.relative_to(CORE)} imports ROS: {names}"
