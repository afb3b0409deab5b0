"""spas_control.trocar_friction: the seal's axial friction removed from the compensated wrench,
numbers by hand (F_c = 1 N, b = 5 N·s/m, v_s = 1 mm/s, the realistic preset's seal)."""

import numpy as np
import pytest

from spas_control.trocar_friction import AxialFriction

SEAL = AxialFriction(1.0, 5.0, 0.001)


def test_coulomb_plus_viscous_outside_the_band_and_a_ramp_inside():
    assert SEAL.force_n(0.02) == pytest.approx(-(1.0 + 0.1))    # sliding in at 20 mm/s
    assert SEAL.force_n(-0.02) == pytest.approx(1.0 + 0.1)      # out
    assert SEAL.force_n(0.0005) == pytest.approx(-(0.5 + 0.0025))  # half the band
    assert SEAL.force_n(0.0) == 0.0


def test_only_the_axial_force_is_removed_and_a_seal_reading_goes_to_zero():
    lateral = np.array([0.7, -0.2, 0.0, 0.04, 0.14, 0.0])       # the wall at 0.2 m
    seal = np.array([0.0, 0.0, SEAL.force_n(0.02), 0.0, 0.0, 0.0])
    out = SEAL.remove(lateral + seal, 0.02)
    np.testing.assert_allclose(out, lateral, atol=1e-15)
    tissue = np.array([0.0, 0.0, -3.0, 0.0, 0.0, 0.0])          # a tip pushing tissue, 3 N
    np.testing.assert_allclose(SEAL.remove(tissue + seal, 0.02), tissue, atol=1e-15)


def test_no_friction_is_the_identity_and_bad_input_is_refused():
    w = np.array([0.1, 0.2, 0.3, 0.01, 0.02, 0.03])
    off = AxialFriction()
    assert not off.active and SEAL.active
    assert off.remove(w, 0.05).tobytes() == w.tobytes()
    with pytest.raises(ValueError, match="band_m_s"):
        AxialFriction(1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="v_axial_m_s"):
        SEAL.remove(w, float("nan"))
