"""`vehicle-sim run`: bag contents, metrics, divergence reported with a non-zero exit and a
readable bag holding only finite values."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")
pytest.importorskip("rclpy")

from rosbags.highlevel import AnyReader  # noqa: E402


def _run(*args):
    return subprocess.run([sys.executable, "-m", "vehicle_sim.cli", "run", *args],
                          capture_output=True, text=True, timeout=600)


def _read(bag):
    out = {}
    with AnyReader([bag]) as r:
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype)))
    return out


def test_run_bump_writes_node_topics(tmp_path):
    bag = tmp_path / "bump"
    p = _run("bump", "--out", str(bag), "--decimate", "10", "--json")
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert not res["diverged"]
    assert res["metrics"]["peak_cg_displacement"] > 0.001
    msgs = _read(bag)
    for topic in ("/vehicle/odom", "/vehicle/imu", "/vehicle/wheel_states", "/vehicle/tire_states",
                  "/vehicle/applied_inputs", "/vehicle/cmd/throttle"):
        assert topic in msgs, topic
    steps = int(round(2.5 / 0.002))
    assert len(msgs["/vehicle/applied_inputs"]) == steps
    assert len(msgs["/vehicle/odom"]) == steps // 10 + 1
    t, odom = msgs["/vehicle/odom"][-1]
    assert t == 2_500_000_000
    assert odom.header.stamp.sec == 2 and odom.header.stamp.nanosec == 500_000_000
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
    assert odom.twist.twist.linear.x == pytest.approx(40 / 3.6, rel=0.05)
    _, imu = msgs["/vehicle/imu"][0]
    assert imu.linear_acceleration.z == pytest.approx(9.80665, rel=0.02)   # moving car; at rest: test_model_behaviour


def test_diverging_run_exits_nonzero_without_nan(tmp_path):
    bag = tmp_path / "diverged"
    p = _run("step-steer", "--integrator", "euler", "--step", "0.02", "--steering-wheel-angle", "2.0",
             "--out", str(bag))
    assert p.returncode == 1, (p.stdout, p.stderr)
    assert "DIVERGED" in p.stderr
    msgs = _read(bag)
    assert len(msgs["/vehicle/odom"]) > 0
    for _, odom in msgs["/vehicle/odom"]:
        vals = [odom.pose.pose.position.x, odom.pose.pose.position.y, odom.twist.twist.linear.x,
                odom.twist.twist.angular.z]
        assert all(math.isfinite(v) for v in vals)


def test_bad_step_is_refused():
    p = _run("bump", "--step", "-1")
    assert p.returncode == 2
    assert "--step" in p.stderr
