"""io/convert.py: the simulator's joint_states and sim/truth messages from one sample (no rclpy needed)."""

import math

import numpy as np
from sensor_msgs.msg import JointState

from gyropto_ros import contract
from gyropto_ros.io.convert import fill_sample, joint_effort, joint_positions, stamp_seconds
from gyropto_ros.sim import SimSample


def test_a_sample_fills_both_messages_with_the_coupling_entry_and_the_stamp():
    sample = SimSample(time=12.345, positions=np.arange(5.0), velocities=np.arange(5.0) + 10,
                       effort=np.arange(5.0) + 20, measured_positions=np.arange(5.0) + 0.5,
                       measured_velocities=np.arange(5.0) + 10.5, generator_power=3.0, coupling_cc=0.013,
                       waves_held=False)
    names = [*contract.JOINT_NAMES, contract.COUPLING]
    measured, truth = JointState(name=names), JointState(name=names)
    fill_sample(measured, truth, sample)
    assert stamp_seconds(measured.header.stamp) == stamp_seconds(truth.header.stamp) == 12.345
    assert joint_positions(measured, contract.JOINT_NAMES) == [0.5, 1.5, 2.5, 3.5, 4.5]
    assert joint_positions(truth, contract.JOINT_NAMES) == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert list(measured.velocity[:5]) == [10.5, 11.5, 12.5, 13.5, 14.5]
    assert joint_effort(measured, contract.COUPLING) == joint_effort(truth, contract.COUPLING) == 0.013
    assert list(truth.effort[:5]) == [20.0, 21.0, 22.0, 23.0, 24.0]
    assert math.isnan(measured.position[5]) and math.isnan(truth.velocity[5])
    assert len(measured.position) == len(measured.velocity) == len(measured.effort) == len(names)
