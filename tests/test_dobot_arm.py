"""The simulated Dobot's arm geometry (simulators.dobot_arm) against figures worked by hand."""

from __future__ import annotations

import math

import pytest

from simulators.dobot_arm import (
    FOREARM,
    HOME_JOINTS,
    REAR_ARM,
    path_within_limits,
    solve,
    tip,
    trapezoid,
    within_limits,
)

NO_TOOL = (0.0, 0.0, 0.0)


def test_the_home_pose_puts_the_tip_where_the_two_arms_at_45_degrees_reach():
    x, y, z = tip(HOME_JOINTS, NO_TOOL)
    half = math.sqrt(0.5)
    assert x == pytest.approx((REAR_ARM + FOREARM) * half)  # 199.40 mm out
    assert y == pytest.approx(0.0, abs=1e-12)
    assert z == pytest.approx((REAR_ARM - FOREARM) * half)  # 8.49 mm below the shoulder


@pytest.mark.parametrize(
    "joints", [HOME_JOINTS, (30.0, 20.0, 10.0), (-60.0, 70.0, 60.0), (85.0, 5.0, -5.0)]
)
@pytest.mark.parametrize("tool", [NO_TOOL, (59.7, 0.0, 0.0), (40.0, 0.0, -12.5)])
def test_solving_for_the_tip_gives_back_the_joints(joints, tool):
    assert solve(*tip(joints, tool), tool) == pytest.approx(joints, abs=1e-9)


def test_a_point_out_of_reach_or_on_the_shoulder_has_no_solution():
    assert solve(REAR_ARM + FOREARM + 1.0, 0.0, 0.0, NO_TOOL) is None
    assert solve(0.0, 0.0, 0.0, NO_TOOL) is None


def test_joint_limits_and_a_straight_path_across_them():
    assert within_limits(HOME_JOINTS)
    assert not within_limits((95.0, 45.0, 45.0))  # J1 past +90
    # from one side of the base to the other: turning J1 is fine, but the straight line runs
    # 3.5 mm past the base's axis, nearer than the arms fold (FOREARM - REAR_ARM = 12 mm)
    left, right = (89.0, 45.0, 45.0), (-89.0, 45.0, 45.0)
    assert path_within_limits(left, right, linear=False, bias=NO_TOOL)
    assert not path_within_limits(left, right, linear=True, bias=NO_TOOL)
    # here the line's middle is reachable, but only with the rear arm past its 0 degree limit
    left, right = (60.0, 0.0, 85.0), (-60.0, 0.0, 85.0)
    middle = [(a + b) / 2 for a, b in zip(tip(left, NO_TOOL), tip(right, NO_TOOL), strict=True)]
    assert solve(*middle, NO_TOOL)[1] < 0.0
    assert not path_within_limits(left, right, linear=True, bias=NO_TOOL)
    assert not path_within_limits(HOME_JOINTS, (0.0, 90.0, 45.0), linear=False, bias=NO_TOOL)


def test_a_move_takes_its_trapezoid_or_triangle_time():
    assert trapezoid(10.0, 10.0, 100.0) == pytest.approx(1.1)  # 0.1 s up, 0.9 s cruise, 0.1 down
    assert trapezoid(0.25, 10.0, 100.0) == pytest.approx(0.1)  # never reaches 10 mm/s
    assert trapezoid(0.0, 10.0, 100.0) == 0.0
