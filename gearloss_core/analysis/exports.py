"""Loss maps in the formats of the tools transmission engineers already use.

* VECTO transmission loss map (``.vtlm``), one file per gear: the VECTO CSV format with the header
  ``Input Speed [rpm],Input Torque [Nm],Torque Loss [Nm]``; input speed and torque on the engine
  (input) side; positive input torque for driving, negative for motoring (coast), and the map must
  contain motoring points; the torque loss is always positive, and VECTO applies it as
  ``output torque = (input torque - torque loss) x gear ratio`` in driving and motoring alike
  [1]_. ``#`` starts a comment line [1]_.
* MATLAB / Simscape table (``.mat``, MATLAB 5 format via :func:`scipy.io.savemat`): the axes and
  loss, torque-loss and efficiency arrays of every gear, for 2-D lookup tables.

References
----------
.. [1] European Commission, VECTO (Vehicle Energy Consumption calculation TOol) user manual:
   "Transmission Loss Map (.vtlm)" and "VECTO CSV format" (file format sections).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..gearbox.transmission_data import gear_label

from ..units import RPM

VTLM_HEADER = ("Input Speed [rpm]", "Input Torque [Nm]", "Torque Loss [Nm]")


class ExportError(ValueError):
    """A map that the target format cannot represent (one line, says why)."""


def torque_loss(input_speeds, total_loss) -> np.ndarray:
    """Loss as a torque at the input shaft, N·m: ``P_loss / omega_in``.

    Parameters
    ----------
    input_speeds : array (n,)
        Input shaft speeds, rad/s (all > 0).
    total_loss : array (n, m)
        Power loss P_in - P_out at each (speed, torque) point, W.

    Returns
    -------
    array (n, m)
        ``T_loss = (P_in - P_out) / omega_in``, N·m.

    Notes
    -----
    With the gear ratio ``i = omega_in / omega_out`` this is ``T_in - T_out / i``, so that
    VECTO's ``T_out = (T_in - T_loss) i`` (VECTO user manual, "Transmission Loss Map") reproduces
    the output torque of the power flow.
    """
    w = np.asarray(input_speeds, dtype=float)
    if w.size == 0 or not np.all(w > 0):
        raise ExportError("torque loss needs input speeds > 0 rpm (P_loss / speed is undefined "
                          "at standstill)")
    return np.asarray(total_loss, dtype=float) / w[:, None]


def _check_map(lm) -> None:
    if not np.all(np.isfinite(lm.total_loss)):
        bad = int(np.count_nonzero(~np.isfinite(lm.total_loss)))
        raise ExportError(f"gear {gear_label(lm.gear)}: {bad} grid points have no loss (outside "
                          "the model's validity domain or not converged): narrow the grid")


def vtlm_rows(lm) -> list[tuple[float, float, float]]:
    """(input speed rpm, input torque N·m, torque loss N·m) of every grid point of one gear's
    :class:`~gearloss_core.chain.LossMap`, in VECTO's conventions (module docstring)."""
    _check_map(lm)
    torques = np.asarray(lm.input_torques, dtype=float)
    if not np.any(torques < 0) or not np.any(torques > 0):
        raise ExportError("a VECTO loss map needs driving (input torque > 0) and motoring "
                          "(input torque < 0) points: give a torque grid from negative to "
                          "positive, e.g. --torques-nm=-450:450:19")
    tl = torque_loss(lm.input_speeds, lm.total_loss)
    if np.any(tl < 0):
        i, j = np.argwhere(tl < 0)[0]
        raise ExportError(f"gear {gear_label(lm.gear)}: negative torque loss {tl[i, j]:.3g} N*m at "
                          f"{lm.input_speeds[i] / RPM:.6g} rpm, {torques[j]:.6g} N*m (VECTO needs "
                          "losses >= 0)")
    return [(float(w / RPM), float(t), float(tl[i, j]))
            for i, w in enumerate(lm.input_speeds) for j, t in enumerate(torques)]


def write_vtlm(path: str | Path, lm, *, comments: Sequence[str] = ()) -> None:
    """One gear's map as a VECTO ``.vtlm`` file (``comments`` become ``#`` lines first)."""
    rows = vtlm_rows(lm)
    with open(path, "w", newline="") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        fh.write(",".join(VTLM_HEADER) + "\n")
        for w, t, loss in rows:
            fh.write(f"{w:.6f},{t:.6f},{loss:.6f}\n")


def read_vtlm(path: str | Path) -> np.ndarray:
    """Rows (speed rpm, torque N·m, torque loss N·m) of a ``.vtlm`` file (comments skipped)."""
    lines = [ln.split("#", 1)[0].strip() for ln in Path(path).read_text().splitlines()]
    lines = [ln for ln in lines if ln]
    header = [h.strip().lower() for h in lines[0].split(",")]
    if header != [h.lower() for h in VTLM_HEADER]:
        raise ExportError(f"{path}: header {lines[0]!r} is not {','.join(VTLM_HEADER)!r}")
    return np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])


def write_mat(path: str | Path, maps: Sequence, *, oil_temperature_c: float,
              loss_model: str, transmission: str) -> None:
    """Loss maps of several gears on one grid as a MATLAB ``.mat`` file.

    Variables: ``gears`` (1×G), ``gear_labels`` (cell), ``input_speed_rpm`` (1×N),
    ``input_speed_rad_s``, ``input_torque_nm`` (1×M), and G×N×M arrays ``total_loss_w``,
    ``mesh_loss_w``, ``bearing_loss_w``, ``efficiency`` (NaN where no power flows) and
    ``torque_loss_nm`` (only if every speed > 0); ``oil_temperature_c``, ``loss_model``,
    ``transmission`` and ``units`` (a struct naming the unit of each variable).
    """
    from scipy.io import savemat

    if not maps:
        raise ExportError("no maps to write")
    w0, t0 = maps[0].input_speeds, maps[0].input_torques
    for lm in maps:
        if not (np.array_equal(lm.input_speeds, w0) and np.array_equal(lm.input_torques, t0)):
            raise ExportError("all gears of a .mat export must share one speed x torque grid")
    stack = {name: np.stack([np.asarray(getattr(lm, key), dtype=float) for lm in maps])
             for name, key in (("total_loss_w", "total_loss"), ("mesh_loss_w", "mesh_loss"),
                               ("bearing_loss_w", "bearing_loss"), ("efficiency", "efficiency"))}
    units = {"input_speed_rpm": "rpm", "input_speed_rad_s": "rad/s", "input_torque_nm": "N*m",
             "total_loss_w": "W", "mesh_loss_w": "W", "bearing_loss_w": "W",
             "efficiency": "1", "oil_temperature_c": "degC"}
    data = {"gears": np.array([lm.gear for lm in maps], dtype=np.int32),
            "gear_labels": np.array([gear_label(lm.gear) for lm in maps], dtype=object),
            "input_speed_rpm": np.asarray(w0, dtype=float) / RPM,
            "input_speed_rad_s": np.asarray(w0, dtype=float),
            "input_torque_nm": np.asarray(t0, dtype=float), **stack,
            "oil_temperature_c": float(oil_temperature_c), "loss_model": str(loss_model),
            "transmission": str(transmission)}
    if np.all(np.asarray(w0) > 0):
        data["torque_loss_nm"] = np.stack([torque_loss(lm.input_speeds, lm.total_loss)
                                           for lm in maps])
        units["torque_loss_nm"] = "N*m"
    data["units"] = units
    savemat(str(path), data, do_compression=True, oned_as="row")
