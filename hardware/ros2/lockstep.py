"""Driving a simulated robot that steps on request (``sim_hw.ros_nodes`` with ``lockstep: true``).

Each ``advance(dt)`` publishes a step request carrying how many trajectories and shears commands were sent so
far (the simulator takes the step only once it has them), waits for the answer, then for what the step
published to arrive here: the joint state at the new time, the e-stop state, the shears answers. Frames are
rendered on request (``trigger``). Everything the mission sees is then what the in-process fake gives, in the
same order, with ROS 2 messages and the adapters in between.
"""

from __future__ import annotations

import json
import threading
import time

from hardware.interfaces import HardwareError
from hardware.ros2.runtime import qos


class LockstepDriver:
    def __init__(self, robot, timeout_s: float = 30.0) -> None:
        from std_msgs.msg import String

        self.robot = robot  # hardware.ros2.robot.RosRobot with a LockstepClock
        self.timeout_s = timeout_s
        self._string = String
        node = robot.runtime.node
        self.cond = threading.Condition()
        self.replies: dict[int, dict] = {}
        self.rendered: dict[int, dict] = {}
        self.seq = 0
        self.renders = 0
        self.wait_s = {"step": 0.0, "state": 0.0, "render": 0.0}
        self.step_pub = node.create_publisher(String, "/vineprune_sim/step", qos(depth=10))
        self.render_pub = node.create_publisher(String, "/vineprune_sim/render", qos(depth=10))
        node.create_subscription(String, "/vineprune_sim/stepped", self._on_stepped, qos(depth=10))
        node.create_subscription(String, "/vineprune_sim/rendered", self._on_rendered, qos(depth=10))
        robot.camera.trigger = self.render

    def _on_stepped(self, msg) -> None:
        with self.cond:
            rep = json.loads(msg.data)
            self.replies[rep["seq"]] = rep
            self.cond.notify_all()

    def _on_rendered(self, msg) -> None:
        with self.cond:
            rep = json.loads(msg.data)
            self.rendered[rep["n"]] = rep
            self.cond.notify_all()

    def wait_ready(self, timeout_s: float = 20.0) -> None:
        """Wait for the simulator, then take a step of 0 s: it publishes the current state for this side."""
        deadline = time.monotonic() + timeout_s
        while not (self.step_pub.get_subscription_count() and self.render_pub.get_subscription_count()):
            if time.monotonic() > deadline:
                raise HardwareError("no lockstep simulator on /vineprune_sim/step")
            time.sleep(0.01)
        time.sleep(0.2)  # let the matching settle both ways before the first request
        self.advance(0.0)

    def _wait(self, table: dict, key: int, what: str) -> dict:
        deadline = time.monotonic() + self.timeout_s
        with self.cond:
            while key not in table:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise HardwareError(f"lockstep: no answer to {what} {key} within {self.timeout_s:.0f} s")
                self.cond.wait(left)
            return table.pop(key)

    def advance(self, dt: float) -> None:
        rr = self.robot
        self.seq += 1
        self.step_pub.publish(self._string(data=json.dumps({
            "seq": self.seq, "dt": dt, "trajectories": rr.arm.sent_count, "shears": rr.shears.sent_count})))
        t0 = time.perf_counter()
        rep = self._wait(self.replies, self.seq, "step")
        t1 = time.perf_counter()
        self.wait_s["step"] += t1 - t0
        t = float(rep["t"])
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            if (rr.arm.latest_stamp() >= t - 1e-9 and rr.arm.health().estop == rep["estop"]
                    and rr.shears.answers >= rep["shears_answered"]):
                break
            time.sleep(0.0002)
        else:
            raise HardwareError(f"lockstep: the state of step {self.seq} (t = {t:.2f} s) did not arrive")
        rr.clock.t = t
        self.wait_s["state"] += time.perf_counter() - t1

    def render(self) -> tuple[bool, str]:
        """Ask for a frame at the current time; (ok, reason)."""
        self.renders += 1
        t0 = time.perf_counter()
        self.render_pub.publish(self._string(data=json.dumps({"n": self.renders})))
        rep = self._wait(self.rendered, self.renders, "render")
        self.wait_s["render"] += time.perf_counter() - t0
        return bool(rep["ok"]), str(rep.get("reason", ""))
