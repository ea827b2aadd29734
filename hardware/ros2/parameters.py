"""The vineprune node's ROS 2 parameters: every leaf of the ``ros2`` config section, by its dotted name
(``arm.trajectory_topic``, ``camera.max_age_s``, ``node.status_hz``), set the ROS way (``--ros-args -p NAME:=VALUE``,
``--params-file FILE`` with ``/**/vineprune: ros__parameters: ...``) over the robot YAML's values, and declared on the
running node read-only (``ros2 param list / get`` show what the mission runs with; a change needs a restart, which
``ros2 param set`` is told). The ROS arguments also carry remappings, the namespace (``-r __ns:=/robot1``) and
``use_sim_time``, which rclpy applies to every node of the context."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from hardware.ros2.config import Ros2Config

RCLPY_OWN = ("use_sim_time", "start_type_description_service")  # parameters every rclpy node has


def leaves(model: BaseModel, prefix: str = "") -> dict[str, Any]:
    """The config's leaf values by dotted name (tuples as lists)."""
    out: dict[str, Any] = {}
    for name in type(model).model_fields:
        value = getattr(model, name)
        key = f"{prefix}{name}"
        if isinstance(value, BaseModel):
            out.update(leaves(value, key + "."))
        else:
            out[key] = list(value) if isinstance(value, tuple) else value
    return out


def parameter_overrides(ros_args: list[str], ros_cfg: Ros2Config) -> dict[str, Any]:
    """The ``ros2.*`` config overrides the ROS arguments' parameters make for the node ``ros_cfg.node.node_name``
    (``-p``, ``--params-file``; rclpy's own ``use_sim_time`` left to rclpy). ValueError naming a parameter the config
    does not have, or ROS arguments rclpy cannot parse."""
    if not ros_args:
        return {}
    from rclpy.context import Context
    from rclpy.node import Node

    ctx = Context()
    try:
        ctx.init(args=["vineprune", *ros_args], domain_id=ros_cfg.network.domain_id)
    except Exception as e:  # rclpy's RCLError / InvalidROSArgumentsError: one line for the operator
        raise ValueError(f"--ros-args: {e}".splitlines()[0]) from None
    try:
        node = Node(ros_cfg.node.node_name, context=ctx, automatically_declare_parameters_from_overrides=True,
                    start_parameter_services=False, enable_rosout=False)
        try:
            given = {name: p.value for name, p in node._parameters.items() if name not in RCLPY_OWN}
        finally:
            node.destroy_node()
    finally:
        ctx.try_shutdown()
    known = leaves(ros_cfg)
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise ValueError(f"--ros-args: parameter {unknown[0]!r} is not one of the node's (a ros2 config key such as "
                         "'arm.trajectory_topic'; `vineprune ros params` lists them)")
    return {f"ros2.{name}": (list(v) if isinstance(v, tuple | list) else v) for name, v in given.items()}


def declare_read_only(node, ros_cfg: Ros2Config) -> None:
    """Declare every leaf of the config on ``node`` read-only, with the value the mission runs with (an unset one,
    None, as a string 'null' would mislead: it is left undeclared)."""
    from rcl_interfaces.msg import ParameterDescriptor

    for name, value in leaves(ros_cfg).items():
        if value is None or (isinstance(value, list) and not value):
            continue
        if isinstance(value, list) and len({type(v) for v in value}) > 1:
            value = [float(v) for v in value]
        node.declare_parameter(name, value, ParameterDescriptor(read_only=True, dynamic_typing=True,
                                                                description="set at start-up; restart to change"))
