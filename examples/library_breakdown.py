"""Library use: where the power goes in gear 2 at the paper's operating point, and a loss map
exported for VECTO and MATLAB.

    python examples/library_breakdown.py [OUTDIR]
"""

import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from gearloss_core.chain import TransmissionModel
from gearloss_core.analysis.exports import write_mat, write_vtlm

RPM = 2 * math.pi / 60


def main(out: Path) -> int:
    model = TransmissionModel()                       # bundled 8-speed, default loss model
    res = model.solve(2, 2250 * RPM, 150.0, oil_temperature_c=90.0)
    p_in, p_out = float(res.input_power[0]), float(res.output_power[0])
    print(f"gear 2, 2250 rpm, 150 N*m, 90 degC: input {p_in:.0f} W, output {p_out:.0f} W, "
          f"loss {float(res.total_loss[0]):.1f} W, efficiency {float(res.efficiency[0]):.4f}")
    for st in res.stages:
        meshes = ", ".join(f"{kind} {float(m.total_w[0]):.1f}" for kind, m in st.meshes.items())
        print(f"  {st.name}: {float(st.total_w[0]):7.1f} W  ({meshes}, "
              f"bearings {float(st.bearings_w[0]):.1f})")
    print(f"  load-independent (open clutch/brake drag, no-load bearing drag, seals): "
          f"{float(res.load_independent_loss[0]):.1f} W")
    balance = p_in - p_out - float(res.total_loss[0])
    print(f"energy balance P_in - P_out - losses = {balance:.2e} W")

    speeds = np.array([1000.0, 2000.0, 3000.0]) * RPM
    torques = np.array([-150.0, -50.0, 50.0, 150.0, 300.0])   # VECTO wants motoring points too
    maps = [model.loss_map(g, speeds, torques, oil_temperature_c=90.0) for g in (1, 2, 3)]
    out.mkdir(parents=True, exist_ok=True)
    for lm in maps:
        write_vtlm(out / f"gear_{lm.gear}.vtlm", lm, comments=["gearloss example"])
    write_mat(out / "loss_maps.mat", maps, oil_temperature_c=90.0,
              loss_model=str(model.loss_model.name), transmission=model.transmission.name)
    print(f"wrote {', '.join(sorted(p.name for p in out.iterdir()))} to {out}")
    return 0 if abs(balance) < 1e-6 * p_in else 1


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="gearloss-"))
    sys.exit(main(target))
