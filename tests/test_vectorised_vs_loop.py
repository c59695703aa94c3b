"""The vectorised mesh loss equals a straightforward per-contact-point loop of the same physics."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from naive_loop import mesh_loss_loop  # noqa: E402

from gearloss_core import MeshOperatingState, get_loss_model, load_transmission  # noqa: E402
from gearloss_core.gearbox.geometry import mesh_geometry  # noqa: E402


@pytest.mark.parametrize("mesh_index", range(8))
def test_vectorised_equals_loop(mesh_index):
    mesh = load_transmission().meshes[mesh_index]
    model = get_loss_model("ehl")
    geo = mesh_geometry(mesh)
    omega = np.array([50.0, 300.0, 0.0, 800.0])
    torque = np.array([20.0, 60.0, 40.0, 0.0])
    ft = torque / geo.pitch_radius_a
    temp = np.array([40.0, 90.0, 90.0, 120.0])
    state = MeshOperatingState(omega_a=omega, omega_b=-omega * mesh.gear_a.teeth / mesh.gear_b.teeth,
                               torque_a=torque, tangential_force=ft, oil_temperature_c=temp)
    vec = model.mesh_loss(mesh, state)
    for i in range(omega.size):
        sl, ro = mesh_loss_loop(model, mesh, omega[i], ft[i], temp[i])
        assert vec.sliding[i] == pytest.approx(sl, rel=1e-10, abs=1e-12)
        assert vec.rolling[i] == pytest.approx(ro, rel=1e-10, abs=1e-12)
    assert vec.sliding[2] == 0 and vec.sliding[3] == 0  # no speed / no load
