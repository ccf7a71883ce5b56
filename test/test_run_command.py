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


@pytest.mark.parametrize("decimate", [1, 7])
def test_batched_outputs_write_the_bag_of_the_per_step_path(tmp_path, monkeypatch, decimate):
    """BagSink keeps each step's output row and the driver's commands as they change, and
    writes them a batch at a time (Plant.batch, BagWriter.write_columns); batches of 333 steps
    here, so that command changes and the schedule's phase fall on batch boundaries: the bag
    the per-step path (Plant.due() after each step) writes, byte for byte. A run cut short
    (KeyboardInterrupt in the driver) closes with the steps run in both."""
    from vehicle_sim.commands.run import BagSink
    from vehicle_sim.model import VehicleModel
    from vehicle_sim.model.scenarios import make_scenario, run_scenario
    from vehicle_sim.plant import Plant
    monkeypatch.setattr(Plant, "BATCH", 333)
    scenario = make_scenario("step-steer", steering_wheel_angle=0.4)
    bags = []
    for batched in (False, True):
        for cut in (None, 1234):
            model = VehicleModel("sedan_macpherson", initial_speed=scenario.initial_speed, road=scenario.road)
            path = tmp_path / f"{batched}_{cut}" / "bag"
            sink = BagSink(path, model, decimate)
            assert sink._batched
            sink._batched = batched
            sink.write_initial()

            def on_step(m, cmd, sink=sink, cut=cut):
                sink.on_step(m, cmd)
                if cut is not None and m.step_count == cut:
                    raise KeyboardInterrupt
            try:
                run_scenario(scenario, model=model, on_step=on_step)
            except KeyboardInterrupt:
                sink.close("interrupted: KeyboardInterrupt")
            else:
                sink.close()
            bags.append(((path / "bag_0.mcap").read_bytes(), (path / "metadata.yaml").read_bytes()))
    per_step, per_step_cut, batched, batched_cut = bags
    assert batched == per_step and batched_cut == per_step_cut
    assert len(per_step_cut[0]) < len(per_step[0]) and b"interrupted" in per_step_cut[1]


@pytest.mark.parametrize("name, periods", [("step-steer", 1), ("launch-and-stop", "node"), ("bump", 7)])
def test_a_compiled_driver_writes_the_bag_of_the_python_driver(tmp_path, monkeypatch, name, periods):
    """`vehicle-sim run` runs the scenario's driver compiled in blocks (run_scenario's on_block:
    the output rows and the driver's commands of each block); its bag is the one the Python
    driver called before every step writes (on_step), byte for byte. Blocks of 250 steps and
    batches of 333, so that block, batch and command-change boundaries fall apart and
    together; the step-steer's commands change every step, launch-and-stop's twice."""
    import argparse

    from vehicle_sim.commands.run import BagSink, output_periods
    from vehicle_sim.model import VehicleModel, scenarios
    from vehicle_sim.model.scenarios import make_scenario, run_scenario
    from vehicle_sim.plant import Plant
    monkeypatch.setattr(Plant, "BATCH", 333)
    monkeypatch.setattr(scenarios, "DRIVEN_BLOCK", 250)
    if periods == "node":
        periods = output_periods(argparse.Namespace(step=0.002, rates={}, decimate=None))
        assert set(periods.values()) == {5}
    bags = []
    for compiled in (True, False):
        scenario = make_scenario(name, steering_wheel_angle=0.4)
        model = VehicleModel("sedan_macpherson", initial_speed=scenario.initial_speed, road=scenario.road)
        path = tmp_path / f"{compiled}" / "bag"
        sink = BagSink(path, model, periods)
        sink.write_initial()
        if compiled:
            assert "on_block" in sink.callback()
            run_scenario(scenario, model=model, **sink.callback())
        else:
            run_scenario(scenario, model=model, on_step=sink.on_step)
        sink.close()
        bags.append(((path / "bag_0.mcap").read_bytes(), (path / "metadata.yaml").read_bytes()))
    assert bags[0] == bags[1]


def test_a_run_bag_holds_the_outputs_at_the_node_rates_unless_rate_says_otherwise(tmp_path, capsys):
    """The one output schedule: by default odom, imu, wheel_states and tire_states at the
    node's shipped publish rate (100 Hz: every 5th step at 2 ms, and the initial state), the
    applied inputs every step; --rate TOPIC=HZ changes one; a rate that does not divide the
    step rate is refused in one line."""
    from vehicle_sim import cli
    from vehicle_sim.recording.writer import read_metadata
    bag = tmp_path / "bump"
    assert cli.main(["run", "bump", "--out", str(bag), "--rate", "imu=50"]) == 0
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in read_metadata(bag)["topics_with_message_count"]}
    steps = int(round(2.5 / 0.002))
    assert counts["/vehicle/applied_inputs"] == steps
    assert counts["/vehicle/odom"] == counts["/vehicle/wheel_states"] == counts["/vehicle/tire_states"] \
        == steps // 5 + 1
    assert counts["/vehicle/imu"] == steps // 10 + 1
    capsys.readouterr()
    assert cli.main(["run", "bump", "--rate", "odom=300"]) == 2
    assert capsys.readouterr().err == ("vehicle-sim run: error: --rate odom=300 does not divide the "
                                       "step rate 500 Hz (--step 0.002)\n")
