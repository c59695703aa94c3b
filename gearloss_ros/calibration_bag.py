"""Calibration data from a bag with measured input and output shafts (``gearloss calibrate
--data BAG``): the analyzer's pairing of every shaft sample with the latest gear and oil
temperature (:func:`gearloss_ros.analyze.pair_inputs`, the validity contract), then every
``every``-th valid sample with a measured output shaft becomes a data point whose measured loss
is ``ω_in·T_in − ω_out·T_out``. Registered as a reader of
:data:`gearloss_core.analysis.calibration.DATA_READERS` (the core never imports this package)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gearloss_core.analysis import calibration as cal
from gearloss_core.chain import TransmissionModel
from gearloss_core.analysis.health import HealthParams

from . import analyze as an
from . import bagio

#: Samples slower than this (rad/s) at either shaft are left out: speed pick-ups read 0 below
#: their threshold (the health monitor's assumption, one parameter for both).
MIN_SPEED = HealthParams().min_speed


def accepts(path: Path) -> bool:
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix == ".mcap"


def read_bag(path: Path, *, input_joint: str = "input_shaft",
             output_joint: str = "output_shaft", every: int = 10, transmission=None,
             **_) -> cal.CalibrationData:
    """Data points of a bag; ``transmission`` (default the bundled 8-speed) decides which gears
    exist and the operating limits, as in ``gearloss analyze``."""
    if every < 1:
        raise cal.CalibrationError(f"--every must be >= 1, got {every}")
    inp = bagio.read_inputs(path, input_joint, output_joint=output_joint)
    smp = an.prepare(inp, "stamp", input_joint)
    model = TransmissionModel(transmission, "none")  # validity and kinematics only
    gear, shift, temp, valid, _, _ = an.pair_inputs(inp, smp, model, "stamp", input_joint)
    o = smp.order
    w_in, t_in, w_out, t_out = inp.speed[o], inp.torque[o], inp.out_speed[o], inp.out_torque[o]
    ok = (valid & np.isfinite(w_out) & np.isfinite(t_out) & (np.abs(w_in) >= MIN_SPEED)
          & (np.abs(w_out) >= MIN_SPEED))
    idx = np.flatnonzero(ok)[::every]
    if idx.size == 0:
        raise cal.CalibrationError(f"{path}: no valid sample with a measured output shaft "
                                   f"(joint '{output_joint}', see --output-joint)")
    return cal.CalibrationData(gear[idx].astype(int), w_in[idx], t_in[idx], temp[idx],
                               output_torque=t_out[idx], output_speed=w_out[idx],
                               source=str(path), sha256=cal.file_sha256(path))


cal.DATA_READERS.append((accepts, read_bag))
