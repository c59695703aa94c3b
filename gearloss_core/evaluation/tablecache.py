"""On-disk cache of loss tables (:mod:`gearloss_core.evaluation.losstable`).

Tables live in ``$GEARLOSS_CACHE_DIR``, else ``$XDG_CACHE_HOME/gearloss``, else
``~/.cache/gearloss`` (an explicit ``cache_dir`` argument overrides all), one file per
configuration, named by a hash of everything the losses depend on: the transmission file's
content and the data actually used (so overridden roughness is another key), the loss model's
name and parameters, the calibration file, the solver options, the loss-torque allocation, the
scope and the load-independent model's parameters, the table domain and grid, the
table format, the package version and the core's source files (a development checkout changes
the physics without changing the version). Files are written atomically (temporary file + rename).

The table of the *standard* configuration (a transmission file as loaded, a loss model by name
with its stored calibration, the default load-independent model; either allocation and either
scope) is built on first use; for any other configuration a table is used
only if one was built explicitly (``gearloss table build``), else the exact solver answers.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

from .._version import __version__
from .losstable import (DEFAULT_GRID, TABLE_FORMAT, LossTable, TableDomain, TableGrid,
                        ProgressBar, table_domain)
from ..losses.registry import LOSS_MODELS, get_loss_model
from ..losses.spinloss import SpinLossModel
from ..gearbox.transmission import load_transmission

ENV_CACHE_DIR = "GEARLOSS_CACHE_DIR"
_CALIBRATION = Path(__file__).resolve().parents[1] / "data" / "ehl_calibration.toml"


def cache_dir(override: str | os.PathLike | None = None) -> Path:
    """The cache directory (not created here)."""
    if override:
        return Path(override)
    if os.environ.get(ENV_CACHE_DIR):
        return Path(os.environ[ENV_CACHE_DIR])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gearloss"


def model_parameters(loss_model) -> dict:
    """The loss model's name and public parameters as JSON-ready values (its identity)."""
    out = {"name": getattr(loss_model, "name", type(loss_model).__name__),
           "class": type(loss_model).__qualname__}
    for k, v in sorted(vars(loss_model).items()):
        if not k.startswith("_"):
            out[k] = repr(v)
    return out


def table_key(model, domain: TableDomain, grid: TableGrid) -> str:
    """Hash identifying the table of a TransmissionModel configuration."""

    tr = model.transmission
    h = hashlib.sha256()
    file_bytes = Path(tr.path).read_bytes() if getattr(tr, "path", None) else b""
    parts = {
        "transmission_file": hashlib.sha256(file_bytes).hexdigest(),
        # the content, not where the file lies (a wheel install and a checkout share tables)
        "transmission_data": hashlib.sha256(repr(replace(tr, path="")).encode()).hexdigest(),
        "loss_model": model_parameters(model.loss_model),
        "calibration": hashlib.sha256(_CALIBRATION.read_bytes()).hexdigest()
        if _CALIBRATION.is_file() else "",
        "solver": [model.torque_tolerance, model.max_iterations,
                   model.unloaded_stage_bearing_loss],
        "loss_allocation": model.loss_allocation,
        "scope": model.scope,
        "spin_loss_model": (model_parameters(model.spin_loss_model)
                            if model.spin_loss_model is not None else None),
        "domain": asdict(domain), "grid": asdict(grid), "format": TABLE_FORMAT,
        "version": __version__, "source": _source_hash(),
    }
    h.update(json.dumps(parts, sort_keys=True).encode())
    return h.hexdigest()


#: Core modules that do not change a table's values (front ends, cross-checks, this module),
#: besides the subpackages above the facade (:data:`_LAYERS_NOT_IN_TABLE`).
_NOT_IN_TABLE = {"evaluators.py", "tablecache.py", "iso14179.py", "outputs.py", "extras.py"}
_LAYERS_NOT_IN_TABLE = {"analysis", "cli"}


def _source_hash() -> str:
    """Hash of the core's source files: a development checkout changes the physics without a
    new version number, and a table of other physics must not be reused."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root)
        if p.name in _NOT_IN_TABLE or rel.parts[0] in _LAYERS_NOT_IN_TABLE:
            continue
        h.update(rel.as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def table_path(model, domain: TableDomain | None = None, grid: TableGrid | None = None,
               directory=None) -> Path:
    """The cache file of a TransmissionModel's table over ``domain`` (default
    :func:`default_domain`) and ``grid`` (default :data:`DEFAULT_GRID`)."""
    key = table_key(model, domain or default_domain(model), grid or DEFAULT_GRID)
    return cache_dir(directory) / f"losstable-{key[:20]}.npz"


def is_standard(model) -> bool:
    """Whether a TransmissionModel uses a transmission file as loaded and a registered loss
    model with its default (stored) parameters — the configuration whose table is built
    automatically on first use."""
    tr, lm = model.transmission, model.loss_model
    if not getattr(tr, "path", None) or model.unloaded_stage_bearing_loss:
        return False
    if getattr(lm, "name", None) not in LOSS_MODELS or type(lm).__name__ == "LossModel":
        return False
    if model.spin_loss_model is not None:  # the default load-independent model only
        if (model_parameters(SpinLossModel(getattr(lm, "lubricant", None)))
                != model_parameters(model.spin_loss_model)):
            return False
    try:
        return (load_transmission(tr.path) == tr
                and model_parameters(get_loss_model(lm.name)) == model_parameters(lm))
    except (ValueError, OSError):
        return False


def build_table(model, path: Path, *, domain: TableDomain | None = None,
                grid: TableGrid | None = None, processes: int = 2, log=None) -> LossTable:
    """Build the table of a configuration over ``domain`` (default :func:`default_domain`) and
    store it at ``path`` (progress bar on stderr)."""

    log = log or _stderr
    domain, grid = domain or default_domain(model), grid or DEFAULT_GRID
    log(f"gearloss: building the loss table ({model.loss_model.name}, "
        f"{model.transmission.name}) -> {path}")
    t0 = time.perf_counter()
    bar = ProgressBar("gearloss: loss table")
    try:
        table = LossTable.build(model, domain, grid, processes=processes, progress=bar)
    finally:
        bar.end()   # a build that stopped early leaves no half line before the next message
    seconds = time.perf_counter() - t0
    table.meta.update(loss_model=model.loss_model.name, transmission=model.transmission.name,
                      loss_allocation=model.loss_allocation, scope=model.scope,
                      built=time.strftime("%Y-%m-%d %H:%M:%S %Z"),
                      build_seconds=round(seconds, 1), version=__version__,
                      key=table_key(model, domain, grid))
    table.save(path)
    log(f"gearloss: loss table written: {path} ({path.stat().st_size / 1e6:.1f} MB, "
        f"{seconds:.0f} s)")
    return table


def default_domain(model) -> TableDomain:
    """The table domain of a TransmissionModel: the :class:`TableDomain` defaults (the range the
    grid's convergence study covered) clipped to the model's validity contract,
    :attr:`TransmissionModel.limits` (:meth:`gearloss_core.gearbox.validity.OperatingLimits.for_transmission`):
    a table never covers points the contract refuses. Points inside the limits but outside this
    domain (e.g. 500–700 N·m or below 20 °C for the bundled 8-speed) are answered by the exact
    solver."""
    d = TableDomain()
    lim = getattr(model, "limits", None)
    if lim is None:
        return d
    return table_domain(
        max_input_speed=min(d.max_input_speed, lim.max_input_speed),
        max_input_torque=min(d.max_drive_torque, lim.max_input_torque),
        min_oil_temperature_c=max(d.min_oil_temperature_c, lim.min_oil_temperature_c),
        max_oil_temperature_c=min(d.max_oil_temperature_c, lim.max_oil_temperature_c))


def get_table(model, *, directory=None, build: bool | None = None, processes: int = 2,
              domain: TableDomain | None = None, log=None) -> LossTable | None:
    """The cached table of a TransmissionModel's configuration (over ``domain``, default
    :func:`default_domain`), building it if it is missing and ``build`` is True (default: only
    for the standard configuration, see :func:`is_standard`). None if there is none (the exact
    solver answers)."""
    domain = domain or default_domain(model)
    path = table_path(model, domain, directory=directory)
    if path.is_file():
        try:
            return LossTable.load(path)
        except ValueError as exc:
            (log or _stderr)(f"gearloss: ignoring unreadable loss table: {exc}")
    if build is None:
        build = is_standard(model)
    if not build:
        return None
    return build_table(model, path, domain=domain, processes=processes, log=log)


def clear(directory=None) -> list[Path]:
    """Delete the cached tables (only files this module writes); returns them."""
    d = cache_dir(directory)
    removed = []
    if d.is_dir():
        for p in sorted(d.glob("losstable-*.npz")):
            p.unlink()
            removed.append(p)
    return removed


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)
