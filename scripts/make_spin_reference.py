"""Write tests/data/spin_reference.npz: open-element drag of the bundled 8-speed on a fixed grid.

Run once from the commit whose spin evaluation is the reference (the last one before the spin
losses were made faster, the parent of the commit that adds this file's output), with that
commit's package importable:

    PYTHONPATH=. .venv/bin/python scripts/make_spin_reference.py --out tests/data/spin_reference.npz

For every shift element with drag data: the drag torque, wetted radius and effective film
temperature of ``SpinLossModel.clutch_drag`` (film heating on, the default) over a grid of slip
speeds × oil temperatures × cooling flows (the element's own flow times a factor), both plate
speeds given (one member at rest and both rotating). tests/test_drag.py compares today's code
with the stored values (≤ 1e-9 relative).

``--update``: rewrite only the values that today's code changes by more than 1e-9 relative (film
temperatures: 1e-9 K),
keeping every other stored value, and print what changed (used once, when the film-temperature
solve was made to converge, see below):

    PYTHONPATH=. .venv/bin/python scripts/make_spin_reference.py --out tests/data/spin_reference.npz --update

History: written from the implementation of fixed-count Newton and 28 film-temperature steps.
Updated once (``--update``, from those stored values) when that solve became a converged one
(wetted gaps: |residual| ≤ 1e-9 K, ``spinloss.HEATING_TOLERANCE_K``; dry gaps in closed form):
the old sequence left dry gaps at one step with the inlet density (the upper end of its bracket
did not contain the root where only ρ(T) changes): 409 film temperatures of elements A/B and 381
of C/D/E moved by more than 1e-9 K, by up to 0.039 K (A, 7000 rpm slip, 140 °C, a tenth of the
cooling flow), their torque and wetted radius unchanged (air shear); and one wetted point of A/B
(7000 rpm slip, −10 °C, 3× the flow), where the old sequence ended 1.6e-7 K off the root next
to the flooded/dry transition, moved by 3.0e-5 in torque (1.1e-8 in wetted radius). All other
stored values stayed within 1e-9.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from gearloss_core.losses.spinloss import SpinLossModel
from gearloss_core.gearbox.transmission import load_transmission

RPM = math.pi / 30.0


def reference_grid():
    """(ω1 rad/s, ω2 rad/s, oil °C, flow factor) arrays, the same for every element."""
    slips = np.array([0.0, 5.0, 50.0, 200.0, 500.0, 1000.0, 2000.0, 3500.0, 5000.0, 7000.0]) * RPM
    base = np.array([0.0, 1500.0]) * RPM  # ω1: brake-like (one plate at rest) and both rotating
    temps = np.array([-10.0, 0.0, 20.0, 25.0, 30.0, 40.0, 60.0, 90.0, 115.0, 140.0])
    flows = np.array([0.0, 0.1, 0.5, 1.0, 3.0])
    s, b, t, f = (a.ravel() for a in np.meshgrid(slips, base, temps, flows, indexing="ij"))
    return b, b + s, t, f


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", required=True)
    ap.add_argument("--update", action="store_true",
                    help="keep the stored values of --out, rewrite only those that today's code "
                         "changes by more than 1e-9 relative (film temperatures: 1e-9 K), and "
                         "report them")
    args = ap.parse_args()
    tr = load_transmission()
    model = SpinLossModel()
    w1, w2, temp, flow = reference_grid()
    data = {"omega_1": w1, "omega_2": w2, "oil_c": temp, "flow_factor": flow}
    for name, el in sorted(tr.shift_elements.items()):
        if el.drag is None:
            continue
        torque, r_e, t_f = (np.empty(w1.size) for _ in range(3))
        for factor in np.unique(flow):
            sel = flow == factor
            drag = dataclasses.replace(el.drag, cooling_flow=el.drag.cooling_flow * factor)
            tq, re, tf = model.clutch_drag(drag, w1[sel], w2[sel], temp[sel])
            torque[sel], r_e[sel], t_f[sel] = tq, re, tf
        data[f"{name}|torque"], data[f"{name}|wetted_radius"] = torque, r_e
        data[f"{name}|film_temperature_c"] = t_f
    if args.update:
        old = np.load(args.out)
        for k in ("omega_1", "omega_2", "oil_c", "flow_factor"):
            assert np.array_equal(old[k], data[k]), f"grid {k} differs from the stored one"
        for k, new in list(data.items()):
            if "|" not in k:
                continue
            stored = old[k]
            # the tests' tolerances: 1e-9 relative, film temperatures 1e-9 K
            moved = (~np.isclose(new, stored, rtol=0.0, atol=1e-9) if k.endswith("temperature_c")
                     else ~np.isclose(new, stored, rtol=1e-9, atol=0.0))
            if moved.any():
                d = np.abs(new - stored)[moved]
                print(f"{k}: {np.count_nonzero(moved)} of {new.size} values rewritten, "
                      f"max change {d.max():.3g} (relative {(d / np.abs(stored[moved])).max():.3g})")
            data[k] = np.where(moved, new, stored)
    np.savez_compressed(args.out, **data)
    print(f"{args.out}: {len(data)} arrays, {w1.size} points per element")


if __name__ == "__main__":
    main()
