"""Guidance's link to the controller drivers: command topics, robotic enable, discovery.

Commands go to the ``.../cmd`` topic of the ``lon_controller`` driver (SpeedAccel) and of
the ``lat_controller`` driver (LateralControl), both asked of the interface manager
(``get_drivers_with_capability``) when the drivers are ready; until it answers, the
defaults ``/<veh>/drivers/controller/cmd`` and ``/<veh>/drivers/steering/cmd``.  Robotic
control is enabled and released through the longitudinal controller's ``enable_robotic``
(SetEnableRobotic), and its ``robot_status`` (RobotStatus) is followed: every controller
topic and service is bound from the capability answer, the defaults only until it comes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from carma import msgs
from carma.guidance.maneuvers import LateralCommand, LongitudinalCommand
from carma.guidance.plugin_host import NodeLog
from carma.msgs import carma_msgs

__all__ = ["ControllerLink"]


class ControllerLink:
    """Publishers and clients for the controller drivers of vehicle namespace ``base``.

    ``node`` creates the publishers and clients; ``note(text)`` sets guidance's status
    message when the controller does not enable robotic control; ``on_robot_status(msg)``
    gets the longitudinal controller's RobotStatus.
    """

    def __init__(self, node: Any, base: str, service_timeout_s: float, note: Callable[[str], None],
                 on_robot_status: Callable[[Any], None] | None = None) -> None:
        self._node = node
        self._log: NodeLog = node.log
        self._timeout_s = service_timeout_s
        self._note = note
        self.lon_topic = f"{base}/drivers/controller/cmd"
        self.lat_topic = f"{base}/drivers/steering/cmd"
        self.enable_service = f"{base}/drivers/controller/enable_robotic"
        self.lon_pub = node.create_publisher(carma_msgs.SpeedAccel, self.lon_topic)
        self.lat_pub = node.create_publisher(carma_msgs.LateralControl, self.lat_topic)
        self.capability_client = node.create_client(
            carma_msgs.GetDriversWithCapability, f"{base}/interface_manager/get_drivers_with_capability")
        self.enable_client = node.create_client(carma_msgs.SetEnableRobotic, self.enable_service)
        self._on_robot_status = on_robot_status
        self.robot_status_topic = f"{base}/drivers/controller/robot_status"
        self._status_sub = (node.create_subscription(carma_msgs.RobotStatus, self.robot_status_topic, on_robot_status)
                            if on_robot_status is not None else None)

    def send(self, now: float, lon: LongitudinalCommand | None, lateral: LateralCommand | None,
             safety_override: bool) -> None:
        """Publish the commands of one period (None: nothing on that topic)."""
        header = msgs.header(now)
        if lon is not None:
            self.lon_pub.publish(carma_msgs.SpeedAccel(header=header, speed_mps=lon.speed_mps,
                                                       max_accel_mps2=lon.max_accel_mps2,
                                                       max_decel_mps2=lon.decel_limit_mps2,
                                                       acc_active=lon.acc_active, safety_override=safety_override))
        if lateral is not None:
            self.lat_pub.publish(carma_msgs.LateralControl(header=header, maneuver=int(lateral.action),
                                                           target_lane=lateral.target_lane,
                                                           end_downtrack_m=lateral.end_downtrack_m))

    def set_robotic(self, enable: bool) -> None:
        """Ask the controller to enable (or release) robotic control; answers are logged."""
        def done(future: Any) -> None:
            try:
                response = future.result()
            except Exception as exc:
                self._log.warn(f"enable_robotic({enable}) failed: {exc}")
                if enable:
                    self._note(f"controller did not enable robotic control: {exc}")
                return
            if not response.success:
                self._log.warn(f"enable_robotic({enable}) refused: {response.message}")
                if enable:
                    self._note(f"controller refused: {response.message}")

        self.enable_client.call_async(carma_msgs.SetEnableRobotic.Request(enable=enable),
                                      timeout_s=self._timeout_s).add_done_callback(done)

    def discover(self) -> None:
        """Ask the interface manager for the controllers' topics and switch to them."""
        for capability, which in (("lon_controller", "lon"), ("lat_controller", "lat")):
            def done(future: Any, capability: str = capability, which: str = which) -> None:
                try:
                    api = list(future.result().api)
                except Exception as exc:
                    self._log.warn(f"no {capability} from the interface manager ({exc}); using defaults")
                    return
                cmd = next((a for a in api if a.endswith("/cmd")), None)
                if cmd is not None:
                    self._use_topic(which, cmd)
                if which == "lon":
                    enable = next((a for a in api if a.endswith("/enable_robotic")), None)
                    if enable is not None and enable != self.enable_service:
                        self.enable_service = enable
                        self.enable_client = self._node.create_client(carma_msgs.SetEnableRobotic, enable)
                    status = next((a for a in api if a.endswith("/robot_status")), None)
                    if status is not None:
                        self._follow_status(status)

            request = carma_msgs.GetDriversWithCapability.Request(capability=capability)
            self.capability_client.call_async(request, timeout_s=self._timeout_s).add_done_callback(done)

    def _follow_status(self, topic: str) -> None:
        if topic == self.robot_status_topic or self._on_robot_status is None:
            return
        if self._status_sub is not None:
            self._node.destroy_subscription(self._status_sub)
        self.robot_status_topic = topic
        self._status_sub = self._node.create_subscription(carma_msgs.RobotStatus, topic, self._on_robot_status)

    def _use_topic(self, which: str, topic: str) -> None:
        if which == "lon" and topic != self.lon_topic:
            self.lon_topic = topic
            self.lon_pub = self._node.create_publisher(carma_msgs.SpeedAccel, topic)
        elif which == "lat" and topic != self.lat_topic:
            self.lat_topic = topic
            self.lat_pub = self._node.create_publisher(carma_msgs.LateralControl, topic)
