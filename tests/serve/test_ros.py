"""`inon ros` end to end against a real ROS 1 master on 127.0.0.1: this test publishes the
RealSense topics of a simulated 640x480 trial and the triggers, and the answer the node
publishes equals `inon predict --bag` on a bag of the same frames."""

from __future__ import annotations

import json
import os
import queue
import shutil
import socket
import subprocess
import sys
import time
import xmlrpc.client
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from inon.ingest.bagwriter import BagFrame, write_bag
from inon.predict import Predictor, Scan
from inon.serve.errors import ServeError
from inon.serve.ros import DropAnswerer, parse_trigger
from inon.serve.samples import depth_millimetres
from inon.trials import Trial
from servecases import GRASPED, TARGET, cli_predict, image_message, simulated

ROSMASTER = shutil.which("rosmaster")


def _rospy_importable() -> bool:
    try:
        import rospy  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True


needs_ros = pytest.mark.skipif(
    ROSMASTER is None or not _rospy_importable(),
    reason="Debian's ROS 1 packages are missing (apt-get install python3-rospy "
    "python3-rosmaster python3-sensor-msgs; then make ros)",
)


def test_triggers_parse_or_fail_in_one_line() -> None:
    assert parse_trigger(" pre ").scan == "pre"
    trigger = parse_trigger(
        json.dumps({"scan": "post", "grasped": "a", "target": "b", "min_confidence": 0.9, "id": 7})
    )
    assert (trigger.grasped, trigger.target, trigger.min_confidence, trigger.id) == (
        "a",
        "b",
        0.9,
        7,
    )
    for bad, message in [
        ("go", "a trigger is 'pre', 'post' or a JSON object"),
        ('{"scan": "during"}', '"scan": "pre" or "post"'),
        ('{"scan": "post", "min_confidence": 2}', "min_confidence must be"),
        ('{"scan": "pre", "grasped": 3}', "grasped must be an object name"),
    ]:
        with pytest.raises(ServeError, match=message):
            parse_trigger(bad)


def test_an_answer_to_a_huge_trigger_stays_small(predictor: Predictor) -> None:
    answerer = DropAnswerer(predictor, grasped=GRASPED, target=TARGET, frame_wait_s=0.0)
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, size=(48, 64, 3), dtype=np.uint8)
    mm = rng.integers(400, 900, size=(48, 64)).astype(np.uint16)
    answerer.on_color(image_message(rgb, 1.0, "rgb8"))
    answerer.on_depth(image_message(mm, 1.0, "16UC1"))
    assert answerer.on_trigger("pre", arrived=1.0) is None
    huge = "z" * 200_000
    for trigger in (
        {"scan": "post", "grasped": huge},
        {"scan": "post", "id": huge},
        {"scan": "post", "min_confidence": [huge]},
        {"scan": "post", "grasped": [huge]},
    ):
        answer = answerer.on_trigger(json.dumps(trigger), arrived=1.0)
        assert answer is not None and "error" in answer
        assert len(json.dumps(answer)) <= 2048, json.dumps(answer)[:300]
    assert len(json.dumps(answerer.on_trigger(huge, arrived=1.0))) <= 2048


def test_a_late_trigger_still_takes_the_frames_of_its_moment(predictor: Predictor) -> None:
    answerer = DropAnswerer(predictor, grasped=GRASPED, target=TARGET, frame_wait_s=0.2)
    rng = np.random.default_rng(0)
    scans = []
    for stamp in (1.0, 1.5, 2.0, 3.0):
        rgb = rng.integers(0, 256, size=(48, 64, 3), dtype=np.uint8)
        mm = rng.integers(400, 900, size=(48, 64)).astype(np.uint16)
        answerer.on_color(image_message(rgb, stamp, "rgb8"))
        answerer.on_depth(image_message(mm, stamp, "16UC1"))
        scans.append(Scan(rgb, mm.astype(np.float32) / np.float32(1000.0)))
    # Both triggers are handled after every frame arrived: the stamps decide.
    assert answerer.on_trigger(json.dumps({"scan": "pre", "stamp": 1.2}), arrived=9.0) is None
    answer = answerer.on_trigger("post", arrived=2.5)  # no stamp: when it arrived
    assert answer is not None and answer["frames"] == {
        "pre": {"color_stamp": 1.0, "depth_stamp": 1.0},
        "post": {"color_stamp": 2.0, "depth_stamp": 2.0},
    }
    expected = predictor.predict(scans[0], scans[2], grasped=GRASPED, target=TARGET)
    assert answer["p_on"] == expected.p_on and answer["id"] is None
    refused = answerer.on_trigger(json.dumps({"scan": "pre", "stamp": 0.5, "id": 4}), 9.0)
    assert refused == {
        "error": "no colour frame at or before 0.500 s (the oldest kept is 1.000 s)",
        "id": 4,
    }
    failed = answerer.on_trigger("post", 9.0)
    assert failed is not None and "without a pre scan" in failed["error"]


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _wait(condition: Any, seconds: float, what: str) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.fixture(scope="module")
def ros_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """A real master (`rosmaster --core`) on a free port of 127.0.0.1; ROS variables that
    keep every node on loopback."""
    home = tmp_path_factory.mktemp("ros-home")
    port = _free_port()
    env = {
        **os.environ,
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
        "ROS_HOSTNAME": "127.0.0.1",
        "ROS_HOME": str(home),
        "ROS_LOG_DIR": str(home / "log"),
    }
    master = subprocess.Popen(
        [ROSMASTER or "rosmaster", "--core", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )

    def up() -> bool:
        try:
            xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).getPid("/inon_test")
        except OSError:
            return False
        return True

    try:
        _wait(up, 60, "the ROS master")
        yield env
    finally:
        master.terminate()
        master.wait(timeout=30)


def _image(rospy: Any, image_type: Any, array: np.ndarray, stamp: int, encoding: str) -> Any:
    message = image_type()
    message.header.stamp = rospy.Time(stamp, 0)
    message.header.frame_id = "camera_color_optical_frame"
    message.height, message.width = array.shape[:2]
    message.encoding = encoding
    message.is_bigendian = 0
    message.step = array.shape[1] * array.itemsize * (array.shape[2] if array.ndim == 3 else 1)
    message.data = np.ascontiguousarray(array).tobytes()
    return message


@needs_ros
def test_the_node_answers_as_inon_predict_on_the_same_frames(
    ros_env: dict[str, str], served_model: Path, ycb_root: Path, tmp_path: Path
) -> None:
    trial: Trial = simulated(GRASPED, TARGET, full_res=True, trial=3)
    # the target's 3D point the simulator records, as a robot's grasp planner would give it
    assert trial.target_location is not None and trial.target_location.point_m is not None
    assert trial.intrinsics is not None
    aimed, camera = trial.target_location.point_m, trial.intrinsics
    frames = [
        (trial.pre_rgb, depth_millimetres(trial.pre_depth), 1),
        (trial.post_rgb, depth_millimetres(trial.post_depth), 2),
    ]
    bag = write_bag(tmp_path / "trial.bag", [BagFrame(s * 10**9, rgb, mm) for rgb, mm, s in frames])
    expected = cli_predict(
        ["--model", str(served_model), "--root", str(ycb_root), "--bag", str(bag)]
        + ["--grasped", GRASPED, "--target", TARGET, "--min-confidence", "0.8"]
        + ["--target-point", ",".join(map(repr, aimed))]
        + ["--intrinsics", ",".join(map(repr, camera))]
    )

    node = subprocess.Popen(
        [str(Path(sys.executable).parent / "inon"), "ros", "--model", str(served_model)]
        + ["--root", str(ycb_root), "--name", "inon", "--min-confidence", "0.8", "--no-keep"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    os.environ.update({k: ros_env[k] for k in ("ROS_MASTER_URI", "ROS_HOSTNAME", "ROS_HOME")})
    import rospy
    from sensor_msgs.msg import Image
    from std_msgs.msg import String

    answers: queue.Queue[dict[str, Any]] = queue.Queue()
    try:
        rospy.init_node("inon_test", anonymous=True, disable_signals=True)
        color = rospy.Publisher("/camera/color/image_raw", Image, queue_size=2)
        depth = rospy.Publisher("/camera/depth/image_rect_raw", Image, queue_size=2)
        trigger = rospy.Publisher("/inon/trigger", String, queue_size=10)
        rospy.Subscriber("/inon/answer", String, lambda m: answers.put(json.loads(m.data)))
        for publisher in (color, depth, trigger):
            _wait(
                lambda p=publisher: p.get_num_connections() > 0 or node.poll() is not None,
                240,
                f"the node to subscribe to {publisher.resolved_name}",
            )
        assert node.poll() is None, node.stdout.read() if node.stdout else ""

        def stream(rgb: np.ndarray, mm: np.ndarray, stamp: int) -> None:
            for _ in range(10):  # a camera streams; the node keeps the latest frame
                color.publish(_image(rospy, Image, rgb, stamp, "rgb8"))
                depth.publish(_image(rospy, Image, mm, stamp, "16UC1"))
                time.sleep(0.1)

        trigger.publish(String(data="post"))  # before any pre scan: an error, not a crash
        refused = answers.get(timeout=60)
        assert "post trigger without a pre scan" in refused["error"]

        # The camera's clock: pre frames at 1 s, post frames at 2 s; each trigger names its
        # moment, so however late the node handles it, it takes that moment's frames.
        stream(*frames[0])
        pre = {"scan": "pre", "grasped": GRASPED, "id": 1, "stamp": 1.5}
        trigger.publish(String(data=json.dumps(pre)))
        stream(*frames[1])
        # where the robot aimed: a 3D point in the camera frame, with the colour intrinsics
        post = {"scan": "post", "target": TARGET, "stamp": 2.5}
        post |= {"target_point": list(aimed), "intrinsics": list(camera)}
        trigger.publish(String(data=json.dumps(post)))
        answer = answers.get(timeout=120)
    finally:
        rospy.signal_shutdown("test done")
        node.terminate()
        output = node.communicate(timeout=30)[0]
    assert "error" not in answer, (answer, output)
    assert answer.pop("frames") == {
        "pre": {"color_stamp": 1.0, "depth_stamp": 1.0},
        "post": {"color_stamp": 2.0, "depth_stamp": 2.0},
    }
    assert answer.pop("id") == 1
    assert answer == expected
    assert answer["target_location"] == {"point_m": list(aimed), "intrinsics": list(camera)}
