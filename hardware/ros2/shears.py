"""The electric shears on an I/O line: a std_srvs/SetBool service (data true closes) or a std_msgs/Bool command
topic with a Bool state topic (true = closed). Non-blocking: ``close()`` / ``open()`` return an action the tree
polls. No answer (or no state change) within ``timeout_s`` makes the action ABORTED and the shears fault
``timeout``; a service answering ``success: false`` passes its message on (``jammed``, ``estop``, ...)."""

from __future__ import annotations

import logging
import threading
import time

from hardware.interfaces import HardwareError, MotionStatus, Shears, ShearsAction, ShearsState
from hardware.ros2.config import ShearsRosConfig
from hardware.ros2.runtime import RosRuntime, qos

log = logging.getLogger(__name__)


class RosShearsAction(ShearsAction):
    def __init__(self, shears: RosShears, close: bool) -> None:
        self._shears = shears
        self.close = close
        self.started = shears.now()
        self.answered: float | None = None  # monotonic time of the service answer
        self._status = MotionStatus.RUNNING
        self._error: str | None = None

    def status(self) -> MotionStatus:
        self._shears._poll(self)
        with self._shears.lock:
            return self._status

    @property
    def error(self) -> str | None:
        with self._shears.lock:
            return self._error


class RosShears(Shears):
    def __init__(self, runtime: RosRuntime, cfg: ShearsRosConfig | None = None, clock=None) -> None:
        from std_msgs.msg import Bool
        from std_srvs.srv import SetBool

        self.cfg = cfg or ShearsRosConfig()
        self.clock = clock  # robot time for the timeouts (wall time when None)
        self.sent_count = 0  # service calls made (the lockstep driver's barrier)
        self.answers = 0  # service answers received
        self.node = runtime.node
        self.lock = threading.RLock()
        self._state = ShearsState.OPEN
        self._fault: str | None = None
        self._action: RosShearsAction | None = None
        self._closed_reading: bool | None = None
        self._bool = Bool
        self.client = None
        self.pub = None
        if self.cfg.interface == "service":
            self.client = self.node.create_client(SetBool, self.cfg.service)
            self._request_type = SetBool.Request
        else:
            if not self.cfg.state_topic:
                raise HardwareError("shears.interface 'topic' needs shears.state_topic (the blades' closed state)")
            self.pub = self.node.create_publisher(Bool, self.cfg.command_topic, qos(depth=1))
        if self.cfg.state_topic:
            self.node.create_subscription(Bool, self.cfg.state_topic, self._on_state, qos(depth=1))

    def now(self) -> float:
        return self.clock.now() if self.clock is not None else time.monotonic()

    def wait_ready(self, timeout_s: float = 10.0) -> None:
        if self.client is not None and not self.client.wait_for_service(timeout_sec=timeout_s):
            raise HardwareError(f"no shears service {self.cfg.service} within {timeout_s:.1f} s")

    # ------------------------------------------------------------------ callbacks
    def _on_state(self, msg) -> None:
        with self.lock:
            self._closed_reading = bool(msg.data)

    def _on_answer(self, action: RosShearsAction, future) -> None:
        res, err = None, "no answer"
        try:
            res = future.result()
        except Exception as e:  # noqa: BLE001 - the call failed in the middleware
            err = f"service call failed: {e}"
        with self.lock:
            self.answers += 1
            if action._status.done:
                return
            action.answered = self.now()
            if res is None:
                self._fail(action, err)
            elif not res.success:
                self._fail(action, res.message or "refused")

    # ------------------------------------------------------------------ state machine (lock held)
    def _fail(self, action: RosShearsAction, reason: str) -> None:
        action._status = MotionStatus.ABORTED
        action._error = reason
        self._state = ShearsState.FAULT
        self._fault = "jammed" if "jam" in reason else "timeout" if reason == "timeout" else reason
        log.warning("shears: %s failed: %s", "close" if action.close else "open", reason)

    def _succeed(self, action: RosShearsAction) -> None:
        action._status = MotionStatus.SUCCEEDED
        self._state = ShearsState.CLOSED if action.close else ShearsState.OPEN
        if not action.close:
            self._fault = None

    def _poll(self, action: RosShearsAction) -> None:
        with self.lock:
            if action._status.done:
                return
            now = self.now()
            if self.cfg.interface == "service":
                done = action.answered is not None and now - action.answered >= self.cfg.settle_s
                if done and self.cfg.state_topic and self._closed_reading is not None:
                    done = self._closed_reading == action.close
            else:  # a closed-position switch says nothing of opening: the travel time (settle_s) must pass too
                done = self._closed_reading == action.close and now - action.started >= self.cfg.settle_s
            if done:
                self._succeed(action)
            elif now - action.started > self.cfg.timeout_s:
                self._fail(action, "timeout")

    def _command(self, close: bool) -> RosShearsAction:
        action = RosShearsAction(self, close)
        if self.client is not None:
            if not self.client.service_is_ready():
                self._fail(action, f"shears service {self.cfg.service} is not available")
                return action
            req = self._request_type()
            req.data = close
            self.sent_count += 1
            fut = self.client.call_async(req)
            fut.add_done_callback(lambda f: self._on_answer(action, f))
        else:  # done when the state topic shows the blades where this command puts them
            assert self.pub is not None  # no service client: the topic interface, with its publisher
            self.pub.publish(self._bool(data=close))
        return action

    # ------------------------------------------------------------------ Shears
    def state(self) -> ShearsState:
        if self._action is not None:
            self._poll(self._action)
        with self.lock:
            return self._state

    def fault(self) -> str | None:
        if self._action is not None:
            self._poll(self._action)
        with self.lock:
            return self._fault

    def close(self) -> ShearsAction:
        with self.lock:
            if self._action is not None:
                self._poll(self._action)
            if self._state == ShearsState.FAULT:
                raise HardwareError(f"shears fault ({self._fault}): open them first")
            if self._state != ShearsState.OPEN:
                raise HardwareError(f"shears are {self._state.value}: can only close from open")
            self._state = ShearsState.CLOSING
            self._action = self._command(True)
            return self._action

    def open(self) -> ShearsAction:
        with self.lock:
            if self._action is not None:
                self._poll(self._action)
            if self._state == ShearsState.OPEN and (self._action is None or self._action._status.done):
                a = RosShearsAction(self, False)
                a._status = MotionStatus.SUCCEEDED
                return a
            if self._action is not None and not self._action._status.done:
                if not self._action.close:  # already opening: that opening goes on
                    return self._action
                self._action._status = MotionStatus.CANCELLED
            self._state = ShearsState.OPENING
            self._action = self._command(False)
            return self._action
