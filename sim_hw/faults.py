"""Fault injection for the fakes: ``FaultPlan`` parsed from strings such as ``shears_jam@p=0.2``.

Grammar: ``KIND@TRIGGER[,TRIGGER...]`` where each trigger is ``key=value``:

- ``p=P``   each opportunity fails with probability P (seeded, so a run is reproducible);
- ``n=N``   the N-th opportunity fails (1-based), once;
- ``t=T``   the first opportunity at or after robot time T s fails, once (``estop`` trips at T);
- ``cut=K`` the opportunity that belongs to cut K fails, once: for ``exec_abort`` the first motion toward
  a cut (it ends with the blades on the vine) started after K-1 shears closes; for ``plan_fail`` the first plan
  toward a cut after K-1 closes; for ``shears_jam`` and ``shears_fault`` the K-th close; for the others the first
  opportunity after K-1 closes; for ``estop`` and ``joint_states_stale`` while close K is under way.
- ``at=F``  (``exec_abort`` only) abort after fraction F of the motion's duration (default 0.5).
- ``clear=D`` (``estop`` only, with ``t`` or ``cut``) the e-stop is cleared D s after it tripped (the operator's
  reset); without it the e-stop stays engaged.
- ``for=D`` (``joint_states_stale`` only) how long the joint states stay stale (s, default 1).
- ``lag=L`` (``slow_camera`` only) how late the frame is (s, default 0.3).
- ``by=M`` (``pose_error`` only) how far the frame's camera pose is off (m, default 0.05).

Kinds and the opportunity each one counts:

| kind | opportunity | effect in the fake |
|---|---|---|
| ``exec_abort`` | ``Arm.execute`` | the motion stops smoothly part-way, on its own path, and ends ABORTED (``injected abort``) |
| ``shears_jam`` | ``Shears.close`` | blades stop half-closed without cutting, the shears report ``jammed`` |
| ``camera_drop`` | ``Camera.capture`` | no frame: ``CameraError('frame dropped')`` |
| ``estop`` | robot time, or close K (``cut=K``) | the arm halts at once, health reports e-stop, commands are refused |
| ``shears_fault`` | ``Shears.close`` | the driver reports a fault (``overcurrent``) and the blades stop without cutting |
| ``depth_holes`` | ``Camera.capture`` | the frame's depth has holes: blobs over about 40 % of the image read 0 (no return) |
| ``joint_states_stale`` | robot time, or close K | the arm's joint states stop updating for ``for=D`` s (default 1) |
| ``plan_fail`` | each plan a mission step asks for | the planner finds nothing (``ik``: injected planning failure) |
| ``missed_detection`` | each segmented frame | the segmenter finds no organ in the frame |
| ``false_detection`` | each segmented frame | the segmenter adds a spur where there is none (a blob on the background) |
| ``slow_camera`` | ``Camera.capture`` | the frame is ``lag=L`` s late: stamped, posed and rendered where the arm was then |
| ``pose_error`` | ``Camera.capture`` on the move | the frame's camera pose is off by ``by=M`` m in a random direction |

A late frame older than ``camera.max_age_s`` is refused as stale (``CameraError``), as the ROS 2 camera refuses it. A
pose error is a frame paired with a pose the camera was not at (its stamp and the joint states disagree while the arm
moves; at rest the pose does not depend on the stamp): a scan view that disagrees with the others (registration
divergence), which registration corrects or drops.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

KINDS = ("exec_abort", "shears_jam", "camera_drop", "estop", "shears_fault", "depth_holes", "joint_states_stale",
         "plan_fail", "missed_detection", "false_detection", "slow_camera", "pose_error")
TRIGGERS = {
    "exec_abort": ("p", "n", "t", "cut", "at"),
    "shears_jam": ("p", "n", "t", "cut"),
    "camera_drop": ("p", "n", "t", "cut"),
    "estop": ("t", "cut", "clear"),
    "shears_fault": ("p", "n", "t", "cut"),
    "depth_holes": ("p", "n", "t", "cut"),
    "joint_states_stale": ("t", "cut", "for"),
    "plan_fail": ("p", "n", "t", "cut"),
    "missed_detection": ("p", "n", "t", "cut"),
    "false_detection": ("p", "n", "t", "cut"),
    "slow_camera": ("p", "n", "t", "cut", "lag"),
    "pose_error": ("p", "n", "t", "cut", "by"),
}


class FaultSpecError(ValueError):
    pass


@dataclass
class FaultSpec:
    kind: str
    p: float | None = None
    n: int | None = None
    t: float | None = None
    cut: int | None = None
    at: float = 0.5
    clear: float | None = None
    duration: float = 1.0  # ``for=``
    lag: float = 0.3  # ``lag=`` (s)
    by: float = 0.05  # ``by=`` (m)
    fired: int = 0
    text: str = ""

    @property
    def once(self) -> bool:
        return self.p is None


def parse_fault(text: str) -> FaultSpec:
    """Parse one fault string; FaultSpecError names what is wrong."""
    if not isinstance(text, str) or "@" not in text:
        raise FaultSpecError(f"fault {text!r}: expected KIND@key=value, e.g. 'shears_jam@p=0.2'")
    kind, _, rest = text.partition("@")
    kind = kind.strip()
    if kind not in KINDS:
        raise FaultSpecError(f"fault {text!r}: unknown kind {kind!r}; known kinds: {', '.join(KINDS)}")
    spec = FaultSpec(kind, text=text)
    for part in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = part.partition("=")
        if not eq:
            raise FaultSpecError(f"fault {text!r}: trigger {part!r} is not key=value")
        if key not in TRIGGERS[kind]:
            raise FaultSpecError(f"fault {text!r}: {kind} takes triggers {', '.join(TRIGGERS[kind])}, not {key!r}")
        try:
            if key in ("n", "cut"):
                v: float | int = int(value)
                if v < 1:
                    raise ValueError
            else:
                v = float(value)
                if not np.isfinite(v) or v < 0:
                    raise ValueError
        except ValueError:
            want = "a positive integer" if key in ("n", "cut") else "a non-negative number"
            raise FaultSpecError(f"fault {text!r}: {key} expects {want}, got {value!r}") from None
        if key in ("clear", "for", "lag", "by") and v <= 0:
            unit = "metres" if key == "by" else "seconds"
            raise FaultSpecError(f"fault {text!r}: {key} expects a positive number of {unit}, got {value!r}")
        if key in ("lag", "by") and v > 10:
            raise FaultSpecError(f"fault {text!r}: {key} must be at most 10, got {value}")
        if key in ("p", "at") and v > 1:
            raise FaultSpecError(f"fault {text!r}: {key} must be in [0, 1], got {value}")
        setattr(spec, "duration" if key == "for" else key, v)
    triggers = [k for k in ("p", "n", "t", "cut") if getattr(spec, k) is not None]
    if len(triggers) != 1:
        raise FaultSpecError(f"fault {text!r}: give exactly one of the triggers p, n, t, cut (got {triggers or 'none'})")
    return spec


@dataclass
class FaultEvent:
    kind: str
    stamp: float
    spec: str
    detail: str = ""


@dataclass
class FaultPlan:
    """The faults the fakes consult, with the counters their triggers need and a log of what fired."""

    specs: list[FaultSpec] = field(default_factory=list)
    seed: int = 0
    counts: dict[str, int] = field(default_factory=lambda: {k: 0 for k in KINDS})
    closes: int = 0
    closing: int = 0
    fired: list[FaultEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed + 7_777)

    @classmethod
    def parse(cls, texts: list[str] | tuple[str, ...], seed: int = 0) -> FaultPlan:
        return cls([parse_fault(t) for t in texts], seed)

    def opportunity(self, kind: str, stamp: float, toward_cut: bool = True) -> FaultSpec | None:
        """Count one opportunity for ``kind`` at robot time ``stamp``; return the spec that fires, if any.
        ``toward_cut``: for motions, whether this one ends on the vine (``cut=K`` triggers only fire on those)."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        n = self.counts[kind]
        for spec in self.specs:
            if spec.kind != kind or (spec.once and spec.fired):
                continue
            fire = False
            if spec.p is not None:
                fire = bool(self.rng.uniform() < spec.p)
            elif spec.n is not None:
                fire = n == spec.n
            elif spec.t is not None:
                fire = stamp >= spec.t
            elif spec.cut is not None:
                if kind in ("shears_jam", "shears_fault"):
                    fire = self.closes + 1 == spec.cut
                else:
                    fire = self.closes == spec.cut - 1 and (kind not in ("exec_abort", "plan_fail") or toward_cut)
            if fire:
                spec.fired += 1
                self.fired.append(FaultEvent(kind, stamp, spec.text))
                return spec
        return None

    def estop_due(self, stamp: float) -> FaultSpec | None:
        return self.due("estop", stamp)

    def due(self, kind: str, stamp: float) -> FaultSpec | None:
        """The not yet fired ``kind`` fault (a timed one: ``estop``, ``joint_states_stale``) due at robot time ``stamp``:
        its time ``t`` has come, or close ``cut`` is under way."""
        for spec in self.specs:
            if spec.kind != kind or spec.fired:
                continue
            due = (spec.t is not None and stamp >= spec.t) or (spec.cut is not None and self.closing == spec.cut)
            if due:
                spec.fired += 1
                self.fired.append(FaultEvent(kind, stamp, spec.text))
                return spec
        return None

    def note_close(self) -> None:
        self.closes += 1
        self.closing = self.closes  # an estop@cut=K trips while close K is under way
