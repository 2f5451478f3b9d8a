"""Shared fixtures: the seed's robot and circle, a 6-DoF arm with a random path."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import cvxtopp as ct


@pytest.fixture(autouse=True)
def _no_cvxpy_noise():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        yield


@pytest.fixture(scope="session")
def two_link() -> ct.Robot:
    return ct.Robot.two_link()


@pytest.fixture(scope="session")
def circle() -> ct.JointPath:
    return ct.JointPath.two_link_circle()


@pytest.fixture(scope="session")
def arm6() -> ct.Robot:
    """The shipped 6-DoF arm with torque limits only (URDF velocity limits removed)."""
    return ct.Robot.arm6(velocity_limits=np.inf)


@pytest.fixture(scope="session")
def random6() -> ct.JointPath:
    return ct.JointPath.random_waypoints(6, n_waypoints=6, seed=1)
