"""One rclpy context with its node and an executor spinning on a background thread.

Every adapter and simulated node lives in a ``RosRuntime``: its own ``rclpy.Context`` (so several can live
in one process, e.g. the simulated robot and the adapters in a test, each on its chosen domain), one or more
nodes, and an executor thread. Callbacks run on that thread; the mission tree ticks on the caller's thread,
so the adapters guard what they share with a lock.

Discovery: ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (Jazzy) is read when a context initialises, so it is set in
the environment just before; ``localhost`` keeps DDS traffic on the loopback interface.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hardware.ros2.config import NetworkConfig

log = logging.getLogger(__name__)

_RANGES = {"localhost": "LOCALHOST", "subnet": "SUBNET", "off": "OFF"}
_env_lock = threading.Lock()


def apply_network_env(net: NetworkConfig) -> None:
    """Set the environment variables rcl reads at context initialisation."""
    if net.discovery_range != "system_default":
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = _RANGES[net.discovery_range]
        os.environ.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above supersedes it
    if net.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(net.domain_id)
    if net.rmw_implementation:
        os.environ["RMW_IMPLEMENTATION"] = net.rmw_implementation


def network_env(net: NetworkConfig) -> dict[str, str]:
    """The environment a child process needs to join the same domain with the same discovery range."""
    env = dict(os.environ)
    if net.discovery_range != "system_default":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = _RANGES[net.discovery_range]
        env.pop("ROS_LOCALHOST_ONLY", None)
    if net.domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(net.domain_id)
    if net.rmw_implementation:
        env["RMW_IMPLEMENTATION"] = net.rmw_implementation
    return env


def qos(depth: int = 10, reliable: bool = True, latched: bool = False) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class RosRuntime:
    """A context, its nodes and a spinning executor. ``close()`` (or the context manager) shuts it down."""

    def __init__(self, net: NetworkConfig | None = None, name: str = "vineprune_hw", threads: int = 1,
                 ros_args: list[str] | None = None) -> None:
        self.net = net or NetworkConfig()
        with _env_lock:
            apply_network_env(self.net)
            self.context = Context()
            # ``ros_args`` (``--ros-args ...``): remappings, the namespace, parameters, use_sim_time for every node
            self.context.init(args=["vineprune", *ros_args] if ros_args else None, domain_id=self.net.domain_id)
        self.domain_id = self.context.get_domain_id()
        self.executor = (SingleThreadedExecutor(context=self.context) if threads <= 1
                         else MultiThreadedExecutor(num_threads=threads, context=self.context))
        self.nodes: list[Node] = []
        self.node = self.add_node(name)
        self._closed = False
        self._thread = threading.Thread(target=self._spin, name=f"{name}-executor", daemon=True)
        self._thread.start()

    def add_node(self, name: str, namespace: str | None = None, parameter_services: bool = False) -> Node:
        node = Node(name, context=self.context, namespace=namespace, start_parameter_services=parameter_services)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except (ExternalShutdownException, rclpy.executors.ShutdownException):
            pass
        except Exception:  # noqa: BLE001 - a callback raised: log it, the adapters notice the silence
            log.exception("executor stopped")

    def now_s(self) -> float:
        """ROS time of this context's node clock (s)."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float, period_s: float = 0.01) -> bool:
        """Poll ``predicate`` until it holds or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(period_s)
        return bool(predicate())

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.executor.shutdown(timeout_sec=2.0)
        except Exception:  # noqa: BLE001
            log.debug("executor shutdown", exc_info=True)
        for node in self.nodes:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001
                log.debug("destroy node", exc_info=True)
        self.context.try_shutdown()
        self._thread.join(timeout=3.0)

    def __enter__(self) -> RosRuntime:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
