"""A user's drive block shared by the benchmarks: the geared drive of tests/test_user_blocks.py."""

from __future__ import annotations

import railstoch as rs
from railstoch.mechanics import stack_matrix


def geared_drive(th_m, th_g, thk, s1, k1, s2, k2, gamma, mu0, t0, beta, r):
    """A drive with a gear stage between motor and wheelset: twists motor–gear θ1 and
    gear–wheelset θ2, the wheelset angle cyclic (five states); outputs M = s2 θ2, M_motor = s1 θ1."""
    o = 0.0
    m = stack_matrix
    return dict(
        coordinates=("twist_1", "twist_2", "phi_k"), velocities=("dtwist_1", "dtwist_2", "omega_k"),
        inputs=("T",), outputs=("M", "M_motor"), units=("N m", "N m"),
        mass=m([[th_m, th_m, th_m], [o, th_g, th_g], [o, o, thk]]),
        damping=m([[k1 - gamma, -gamma, -gamma], [-k1, k2, o], [o, -k2, t0 * beta * r**2]]),
        stiffness=m([[s1, o, o], [-s1, s2, o], [o, -s2, o]]),
        input_matrix=m([[o], [o], [-mu0 * r]]),
        cq=m([[o, s2, o], [s1, o, o]]), cv=m([[o, o, o], [o, o, o]]), ca=m([[o, o, o], [o, o, o]]),
        feedthrough=m([[o], [o]]))


GEARED = rs.BlockModel(geared_drive, {
    "th_m": 300.0, "th_g": 120.0, "thk": 250.0, "s1": 4e6, "k1": 400.0, "s2": 2e6, "k2": 300.0, "gamma": -2000.0,
    "mu0": "adhesion.adhesion_coefficient", "t0": "adhesion.static_wheel_load", "beta": "adhesion.creep_slope",
    "r": "vehicle.wheel_radius"}, units={"s2": "N m/rad", "gamma": "N m s/rad"}, name="geared")
