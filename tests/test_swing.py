"""Eqs. 3-5 at their boundary conditions (Sec. 3.3)."""

import numpy as np
import pytest

from repro.control.swing import sample_trajectory, stop_time, swing_x, swing_z

SO, HO, TY = 0.2, 0.05, 0.5


@pytest.mark.parametrize("mu", [0.0, 0.05, 0.1, 0.2])
def test_endpoints_and_apex(mu):
    assert swing_x(0.0, SO, TY, mu)[0] == pytest.approx(-SO / 2)
    assert swing_x(TY - 1e-12, SO, TY, mu)[0] == pytest.approx(SO / 2, abs=1e-9)
    assert swing_z(TY / 2, HO, TY)[0] == pytest.approx(HO)
    assert swing_z(0.0, HO, TY)[0] == pytest.approx(0.0)
    assert swing_z(TY - 1e-12, HO, TY)[0] == pytest.approx(0.0, abs=1e-9)
    # x is monotone, z never exceeds the apex
    tr = sample_trajectory(SO, HO, TY, mu)
    assert np.all(np.diff(tr["x"]) >= -1e-15)
    assert max(tr["z"]) <= HO + 1e-12


def test_stop_intervals_have_zero_velocity_and_acceleration():
    mu = 1 / 20
    tp = stop_time(mu, TY)
    assert tp == pytest.approx(TY / 20)
    for t in np.linspace(0, tp, 20, endpoint=False):
        assert swing_x(t, SO, TY, mu)[1:] == (0.0, 0.0)
    for t in np.linspace(TY - tp, TY, 20, endpoint=False):
        assert swing_x(t, SO, TY, mu)[1:] == (0.0, 0.0)
    # continuous at the segment joins: velocity and acceleration vanish there too
    for t in (tp, TY - tp - 1e-12):
        _, dx, ddx = swing_x(t, SO, TY, mu)
        assert abs(dx) < 1e-9 and abs(ddx) < 1e-6


def test_z_velocity_zero_at_start_apex_end():
    for t in (0.0, TY / 2, TY - 1e-12):
        assert abs(swing_z(t, HO, TY)[1]) < 1e-9
    # z velocity is positive on the way up, negative on the way down
    assert swing_z(TY / 4, HO, TY)[1] > 0 and swing_z(3 * TY / 4, HO, TY)[1] < 0


@pytest.mark.parametrize("mu", [0.0, 0.05, 0.2])
def test_derivatives_match_finite_differences(mu):
    h = 1e-6
    for t in np.linspace(0.01, TY - 0.01, 37):
        x0, dx, ddx = swing_x(t, SO, TY, mu)
        xp, dxp, _ = swing_x(t + h, SO, TY, mu)
        xm, dxm, _ = swing_x(t - h, SO, TY, mu)
        assert dx == pytest.approx((xp - xm) / (2 * h), abs=1e-5)
        assert ddx == pytest.approx((dxp - dxm) / (2 * h), abs=1e-3)
        z0, dz, ddz = swing_z(t, HO, TY)
        zp, dzp, _ = swing_z(t + h, HO, TY)
        zm, dzm, _ = swing_z(t - h, HO, TY)
        assert dz == pytest.approx((zp - zm) / (2 * h), abs=1e-5)
        if abs(t - TY / 2) > 2 * h:
            assert ddz == pytest.approx((dzp - dzm) / (2 * h), abs=1e-3)
