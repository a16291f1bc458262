"""The Transform Server node: tf topics in, lookup_transform service out."""

import math

import pytest

from carma import msgs
from carma.core import Node
from carma.environment.transform import StampedTransform, Transform
from carma.environment.transform.conversions import to_msg
from carma.environment.transform.node import TransformServerNode
from carma.msgs import carma_msgs, tf2_msgs


class Caller(Node):
    def on_configure(self):
        self.tf = self.create_publisher(tf2_msgs.TFMessage, "/veh1/tf")
        self.tf_static = self.create_publisher(tf2_msgs.TFMessage, "/veh1/tf_static")
        self.client = self.create_client(carma_msgs.LookupTransform, "/veh1/lookup_transform")


@pytest.fixture
def setup(sim_ctx):
    server = sim_ctx.add_node(TransformServerNode, "transform_server", "/veh1")
    caller = sim_ctx.add_node(Caller, "caller", "/veh1")
    caller.tf_static.publish(tf2_msgs.TFMessage(transforms=[
        to_msg(StampedTransform("base_link", "radar", 0.0, Transform((2.0, 0.0, 0.5))))]))
    caller.tf.publish(tf2_msgs.TFMessage(transforms=[
        to_msg(StampedTransform("odom", "base_link", 1.0, Transform.from_planar(0.0, 0.0, 0.0))),
    ]))
    caller.tf.publish(tf2_msgs.TFMessage(transforms=[
        to_msg(StampedTransform("odom", "base_link", 2.0, Transform.from_planar(10.0, 0.0, math.pi / 2))),
    ]))
    sim_ctx.spin_for(0.1)
    return sim_ctx, server, caller


def lookup(caller, target, source, time_s):
    return caller.client.call(carma_msgs.LookupTransform.Request(
        target_frame=target, source_frame=source, time=msgs.stamp(time_s)), timeout_s=1.0)


def test_lookup_service_interpolates(setup):
    _ctx, _server, caller = setup
    resp = lookup(caller, "odom", "radar", 1.5)
    assert resp.error_code == carma_msgs.LookupTransform.Response.NO_ERROR
    t = resp.transform
    assert (t.header.frame_id, t.child_frame_id) == ("odom", "radar")
    assert t.transform.translation.x == pytest.approx(5.0 + 2.0 * math.cos(math.pi / 4))


def test_lookup_service_time_zero_is_latest(setup):
    _ctx, _server, caller = setup
    resp = lookup(caller, "odom", "base_link", 0.0)
    assert resp.error_code == 0
    assert msgs.to_seconds(resp.transform.header.stamp) == 2.0


def test_lookup_service_no_transform_exists(setup):
    _ctx, _server, caller = setup
    resp = lookup(caller, "odom", "lidar", 1.5)
    assert resp.error_code == carma_msgs.LookupTransform.Response.NO_TRANSFORM_EXISTS
    assert "lidar" in resp.message


def test_lookup_service_could_not_extrapolate(setup):
    _ctx, _server, caller = setup
    resp = lookup(caller, "odom", "radar", 7.0)
    assert resp.error_code == carma_msgs.LookupTransform.Response.COULD_NOT_EXTRAPOLATE


def test_malformed_transform_is_dropped_and_logged(setup):
    ctx, server, caller = setup
    bad = to_msg(StampedTransform("odom", "wheel", 1.0, Transform()))
    bad.transform.rotation.w = 0.0
    caller.tf.publish(tf2_msgs.TFMessage(transforms=[bad]))
    ctx.spin_for(0.1)
    assert "wheel" not in server.buffer.frames()
    assert ctx.callback_errors == []
