"""The ROS 1 node `inon ros`: answers for a running robot on its own topics.

It subscribes to the RealSense colour and depth topics and keeps their last frames (decoded
only when used). A **trigger topic** (`~trigger`, std_msgs/String) takes the scans: "pre"
before the drop, "post" after it, each the latest frames at the trigger's moment; on "post"
the node predicts and publishes the answer on `~answer` (std_msgs/String holding the JSON of
`inon predict`, plus the stamps of the frames it used).

Why a topic rather than a service: the robot's task loop never blocks on the node (the answer
arrives on `~answer` whenever it is ready, latched for late subscribers); a trigger is
recorded by `rosbag record` beside the camera streams, so a session replays offline exactly;
it can be sent from anything, `rostopic pub` included; and it needs no message package of its
own (std_srvs/Trigger carries no object names, and a custom .srv needs catkin's code
generation).

A trigger is either a bare "pre" / "post" (the objects then come from --grasped / --target)
or JSON: {"scan": "pre"|"post", "grasped": A, "target": B, "min_confidence": 0.8,
"stamp": ROS time in s (the moment of the scan; default: when the trigger arrives), "id": any,
and where the target is, one of "target_pixel": [u, v], "target_box": [u0, v0, u1, v1] (the
colour image's pixels) or "target_point": [x, y, z] (metres, the colour camera's optical frame)
with "intrinsics": [fx, fy, cx, cy] (K[0], K[4], K[2], K[5] of its CameraInfo)}. The location
rides on the trigger, like the object names, so one recorded message says what the robot aimed
at for that drop; on "pre" or "post" (post wins). The answer repeats the "id", so a robot can
match answers to its drops, and says which box of the image the detector looked at. A trigger
that cannot be answered (no frame yet, unknown object, bad frame, a location outside the image)
publishes {"error": one line, "id": ...} on `~answer` and logs it; the node goes on.

rospy and the message packages come from Debian (python3-rospy, python3-sensor-msgs); `make
ros` makes this venv see them (see the Makefile).
"""

from __future__ import annotations

import json
import math
import threading
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from inon.errors import InonError, echo
from inon.ingest.images import decode_color, decode_depth
from inon.ingest.scans import checked_depth, checked_scan
from inon.ingest.topics import DEFAULT_COLOR_TOPIC, DEFAULT_DEPTH_TOPIC
from inon.predict import Predictor, Scan
from inon.serve.errors import ServeError
from inon.serve.freshness import RegistryWatch
from inon.trials.errors import TrialsError
from inon.trials.location import LocationRequest, parse_location

if TYPE_CHECKING:
    from inon.serve.keeper import Keeper

IMAGE_TYPE = "sensor_msgs/msg/Image"
_WORDS = {"color": "colour", "depth": "depth"}  # the frames' names in messages
ROS_PACKAGES_HINT = (
    "rospy is not importable: install Debian's python3-rospy python3-rosmaster "
    "python3-sensor-msgs (apt-get) and run `make ros` to let this venv see them"
)


def import_rospy() -> Any:
    try:
        import rospy
    except ImportError as error:
        raise ServeError(ROS_PACKAGES_HINT, status=500) from error
    return rospy


@dataclass(frozen=True)
class Trigger:
    scan: str  # "pre" or "post"
    grasped: str | None = None
    target: str | None = None
    min_confidence: float | None = None
    stamp: float | None = None  # ROS time (s) the scan is of; None: when the trigger arrived
    id: Any = None
    target_location: LocationRequest | None = None  # where O_T is in the scans


MAX_ID_CHARS = 256  # a trigger's id, echoed in its answer


def parse_trigger(text: str) -> Trigger:
    """A trigger message: "pre", "post", or a JSON object (see the module docstring)."""
    text = text.strip()
    if text in ("pre", "post"):
        return Trigger(text)
    try:
        data = json.loads(text)
    except ValueError as error:
        raise ServeError(
            f"a trigger is 'pre', 'post' or a JSON object, got {text[:80]!r}"
        ) from error
    if not isinstance(data, dict) or data.get("scan") not in ("pre", "post"):
        raise ServeError(f'a JSON trigger needs "scan": "pre" or "post", got {text[:80]!r}')
    confidence = data.get("min_confidence")
    if confidence is not None and (
        not isinstance(confidence, int | float) or not 0.5 <= float(confidence) <= 1.0
    ):
        raise ServeError(f"min_confidence must be a number from 0.5 to 1, got {echo(confidence)}")
    stamp = data.get("stamp")
    if stamp is not None and (not isinstance(stamp, int | float) or not math.isfinite(stamp)):
        raise ServeError(f"stamp must be a time in seconds, got {echo(stamp)}")
    for key in ("grasped", "target"):
        if data.get(key) is not None and not isinstance(data[key], str):
            raise ServeError(f"{key} must be an object name, got {echo(data[key])}")
    if len(json.dumps(data.get("id"))) > MAX_ID_CHARS:  # sent back with every answer
        raise ServeError(f"id must be at most {MAX_ID_CHARS} characters of JSON")
    try:
        location = parse_location(
            pixel=data.get("target_pixel"),
            box=data.get("target_box"),
            point=data.get("target_point"),
            intrinsics=data.get("intrinsics"),
        )
    except TrialsError as error:
        raise ServeError(error.reason) from None
    return Trigger(
        scan=data["scan"],
        grasped=data.get("grasped"),
        target=data.get("target"),
        min_confidence=None if confidence is None else float(confidence),
        stamp=None if stamp is None else float(stamp),
        id=data.get("id"),
        target_location=location,
    )


def _stamp(message: Any) -> float:
    stamp = message.header.stamp
    return float(stamp.secs) + float(stamp.nsecs) * 1e-9


class DropAnswerer:
    """The node's logic without ROS: frames in, triggers in, answers out (JSON-able dicts).

    A scan is the pair of the latest colour and depth frames stamped at or before the
    trigger's moment (its "stamp", else when it arrived). Each topic's frames arrive in order,
    so once a frame stamped later has arrived on both topics (or `frame_wait_s` has passed)
    the choice is final: a trigger handled late, on a busy machine, still gets the frames of
    its moment, not newer ones. The last `history` frames of each topic are kept (raw,
    decoded only when used). Thread-safe: rospy calls each callback from its own thread.
    """

    def __init__(
        self,
        predictor: Predictor,
        *,
        grasped: str | None = None,
        target: str | None = None,
        min_confidence: float | None = None,
        history: int = 30,
        frame_wait_s: float = 1.0,
        keeper: Keeper | None = None,
    ) -> None:
        self.predictor = predictor
        self.keeper = keeper
        self.watch = RegistryWatch(predictor)  # objects registered while the node runs
        self.grasped = grasped
        self.target = target
        self.min_confidence = min_confidence
        self.frame_wait_s = frame_wait_s
        self._arrived = threading.Condition()
        self._frames: dict[str, deque[tuple[float, Any]]] = {
            "color": deque(maxlen=history),
            "depth": deque(maxlen=history),
        }
        self._pre: tuple[Scan, dict[str, float]] | None = None
        self._pre_trigger: Trigger | None = None

    def on_color(self, message: Any) -> None:
        self._add("color", message)

    def on_depth(self, message: Any) -> None:
        self._add("depth", message)

    def _add(self, topic: str, message: Any) -> None:
        with self._arrived:
            self._frames[topic].append((_stamp(message), message))
            self._arrived.notify_all()

    def _frames_at(self, moment: float) -> dict[str, tuple[float, Any]]:
        def settled() -> bool:
            return all(f and f[-1][0] > moment for f in self._frames.values())

        with self._arrived:
            self._arrived.wait_for(settled, timeout=self.frame_wait_s)
            chosen = {}
            for topic, frames in self._frames.items():
                before = [frame for frame in frames if frame[0] <= moment]
                if before:
                    chosen[topic] = before[-1]
                elif frames:
                    raise ServeError(
                        f"no {_WORDS[topic]} frame at or before {moment:.3f} s (the oldest kept is "
                        f"{frames[0][0]:.3f} s)"
                    )
            return chosen

    def _scan(self, which: str, moment: float) -> tuple[Scan, dict[str, float]]:
        chosen = self._frames_at(moment)
        missing = [_WORDS[topic] for topic in ("color", "depth") if topic not in chosen]
        if missing:
            raise ServeError(f"{which} trigger before any {' or '.join(missing)} frame arrived")
        (color_stamp, color), (depth_stamp, depth) = chosen["color"], chosen["depth"]
        try:
            rgb = decode_color(color, IMAGE_TYPE)
            metres = checked_depth(decode_depth(depth, IMAGE_TYPE), None)
        except InonError as error:
            raise ServeError(f"{which} frame: {error.reason}") from error
        if rgb.shape[:2] != metres.shape:
            raise ServeError(
                f"{which} frames differ in size: colour {rgb.shape[1]}x{rgb.shape[0]}, depth "
                f"{metres.shape[1]}x{metres.shape[0]} (use the aligned depth topic)"
            )
        scan = checked_scan(rgb, metres, which)
        return scan, {"color_stamp": color_stamp, "depth_stamp": depth_stamp}

    def on_trigger(self, text: str, arrived: float) -> dict[str, Any] | None:
        """The answer to publish (None after a "pre" trigger, which only takes the scan).
        `arrived`: the ROS time (s) the trigger came, its moment when it names none."""
        trigger: Trigger | None = None
        try:
            trigger = parse_trigger(text)
            moment = trigger.stamp if trigger.stamp is not None else arrived
            if trigger.scan == "pre":
                scan = self._scan("pre", moment)
                with self._arrived:
                    self._pre, self._pre_trigger = scan, trigger
                return None
            return self._answer(trigger, moment)
        except InonError as error:
            return {"error": str(error), "id": None if trigger is None else trigger.id}

    def _answer(self, trigger: Trigger, moment: float) -> dict[str, Any]:
        with self._arrived:
            pre, pre_trigger = self._pre, self._pre_trigger
        if pre is None or pre_trigger is None:
            raise ServeError("post trigger without a pre scan: send 'pre' before the drop")
        post = self._scan("post", moment)

        def choose(key: str) -> Any:
            for source in (getattr(trigger, key), getattr(pre_trigger, key)):
                if source is not None:
                    return source
            return getattr(self, key)

        grasped, target = choose("grasped"), choose("target")
        if grasped is None or target is None:
            raise ServeError(
                "no objects named: give grasped and target in the trigger or --grasped/--target"
            )
        request = trigger.target_location or pre_trigger.target_location
        location = None
        if request is not None:
            height, width = pre[0].rgb.shape[:2]
            try:
                location = request.located(width, height)
            except TrialsError as error:
                raise ServeError(error.reason) from None
        self.watch.check()
        prediction = self.predictor.predict(
            pre[0], post[0], grasped=grasped, target=target, target_location=location
        )
        for relation, p in (("in", prediction.p_in), ("on", prediction.p_on)):
            if p is not None and not math.isfinite(p):
                raise ServeError(f"the model gave a non-finite P({relation}) for these scans")
        answer = self.predictor.answer(prediction, choose("min_confidence"))
        answer["frames"] = {"pre": pre[1], "post": post[1]}
        answer["id"] = trigger.id if trigger.id is not None else pre_trigger.id
        if self.keeper is not None:
            answer["kept"] = self.keeper.keep(
                pre[0],
                post[0],
                answer,
                source="ros",
                target_location=None if location is None else location.to_json(),
            )
        with self._arrived:
            self._pre, self._pre_trigger = None, None  # one answer per drop
        return answer


def run_node(
    predictor: Predictor,
    *,
    name: str = "inon",
    color_topic: str = DEFAULT_COLOR_TOPIC,
    depth_topic: str = DEFAULT_DEPTH_TOPIC,
    grasped: str | None = None,
    target: str | None = None,
    min_confidence: float | None = None,
    keeper: Keeper | None = None,
) -> None:
    """Start the node and serve until ROS shuts it down."""
    rospy = import_rospy()
    from sensor_msgs.msg import Image
    from std_msgs.msg import String

    rospy.init_node(name)
    answerer = DropAnswerer(
        predictor,
        grasped=grasped,
        target=target,
        min_confidence=min_confidence,
        keeper=keeper,
    )
    publisher = rospy.Publisher("~answer", String, queue_size=10, latch=True)

    def on_trigger(message: Any) -> None:
        answer = answerer.on_trigger(message.data, rospy.get_rostime().to_sec())
        if answer is None:
            rospy.loginfo("inon: pre scan taken")
            return
        if "error" in answer:
            rospy.logerr("inon: %s", answer["error"])
        publisher.publish(String(data=json.dumps(answer)))

    big = 1 << 24  # a 640x480 rgb8 frame is 0.9 MB: room for a few in the socket buffer
    rospy.Subscriber(color_topic, Image, answerer.on_color, queue_size=1, buff_size=big)
    rospy.Subscriber(depth_topic, Image, answerer.on_depth, queue_size=1, buff_size=big)
    rospy.Subscriber("~trigger", String, on_trigger, queue_size=10)
    rospy.loginfo(
        "inon: listening to %s and %s; triggers on %s, answers on %s",
        color_topic,
        depth_topic,
        rospy.resolve_name("~trigger"),
        rospy.resolve_name("~answer"),
    )
    rospy.spin()
