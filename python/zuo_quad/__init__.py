"""zuo_quad: the Zuo quadrotor (the project's plant crate) and the paper's PD/TD laws, from Python.

Zuo, "Quadrotor Trajectory Tracking Control: a PD Control Algorithm": the rigid body and rotors
of eqs. (1)-(7), the position law (9), the attitude commands (14)/(17), the thrust (13), the
tracking differentiator (21) and the torque laws (22) and (20), all run by the project's Rust
code (this package wraps it and computes nothing itself).

Frames and units are the paper's: world ENU and body FLU (z up), SI units, angles in radians.
A state is 13 floats: position (m), velocity (m/s), attitude quaternion (w, x, y, z; body to
world), body rates (rad/s).

- ``reproduce(case, ...)``: the paper's Section 5, the figures of ``offboard reproduce --json``.
- ``Plant``, ``VecPlant``: one plant, or n stepped at once over the cores.
- ``Controller`` and its parts: ``PositionLaw``, ``attitude_command``, ``thrust``,
  ``TrackingDifferentiator``, ``AttitudeLaw``, ``Mixer``; ``Trajectory``; ``divergence``.
- ``AttitudeLoop``: vehicle-sim's attitude and rate loops (attitude-and-thrust actions).
- ``VehicleSim``: vehicle-sim's MAVLink vehicles in-process, for pymavlink and MAVSDK.
- ``zuo_quad.envs``: Gymnasium environments ``zuo_quad/Hover-v0`` and
  ``zuo_quad/TrackRectangle-v0``, registered when ``zuo_quad.envs`` is imported (or name it
  in the id: ``gymnasium.make("zuo_quad.envs:zuo_quad/Hover-v0")``).
"""

from ._native import (
    AttitudeLaw,
    AttitudeLoop,
    Controller,
    Mixer,
    Plant,
    PositionLaw,
    TrackingDifferentiator,
    Trajectory,
    VecPlant,
    __version__,
    attitude_command,
    divergence,
    euler_from_quaternion,
    quaternion_from_euler,
    reproduce,
    thrust,
)
from .vehicle import VehicleSim

__all__ = [
    "AttitudeLaw",
    "AttitudeLoop",
    "Controller",
    "Mixer",
    "Plant",
    "PositionLaw",
    "TrackingDifferentiator",
    "Trajectory",
    "VecPlant",
    "VehicleSim",
    "__version__",
    "attitude_command",
    "divergence",
    "euler_from_quaternion",
    "quaternion_from_euler",
    "reproduce",
    "thrust",
]
