"""The simulated operator: engages through the guidance service, and after a
disengagement stays disengaged unless the scenario says ``reengage: true``."""

import pytest

from carma import msgs
from carma.core import Context, Node
from carma.core.errors import ConfigError
from carma.msgs import carma_msgs
from carma.sim.operator import SimOperatorNode


class FakeGuidance(Node):
    """Answers /veh1/guidance/engage and publishes its state; ``drop()`` disengages."""

    def on_configure(self):
        self.gstate = "ACTIVE"
        self.engage_calls = 0
        self.pub = self.create_publisher(carma_msgs.GuidanceState, "/veh1/guidance/state")
        self.create_service(carma_msgs.SetGuidanceEngaged, "/veh1/guidance/engage", self._engage)
        self.create_timer(0.1, self._publish)

    def _engage(self, request):
        self.engage_calls += 1
        self.gstate = "ENGAGED" if request.engage else "ACTIVE"
        self._publish()
        return carma_msgs.SetGuidanceEngaged.Response(success=True, message=self.gstate)

    def drop(self):
        self.gstate = "ACTIVE"
        self._publish()

    def _publish(self):
        self.pub.publish(carma_msgs.GuidanceState(header=msgs.header(self.now()), state_name=self.gstate))


def _run(operator_params):
    ctx = Context.simulated()
    guidance = ctx.add_node(FakeGuidance, "guidance", "/veh1/guidance")
    operator = ctx.add_node(SimOperatorNode, "operator", "/veh1/ui", operator_params)
    ctx.spin_until(3.0)
    engaged_first = guidance.gstate
    guidance.drop()
    ctx.spin_until(8.0)
    ctx.shutdown()
    return guidance, operator, engaged_first


def test_operator_engages_once_and_stays_disengaged_by_default():
    guidance, operator, engaged_first = _run({"engage_at_s": 1.0})
    assert engaged_first == "ENGAGED"
    assert guidance.gstate == "ACTIVE"  # not pressed again after the disengagement
    assert guidance.engage_calls == 1
    assert operator.disengagements == 1 and not operator.wants_engaged


def test_operator_reengages_when_the_scenario_says_so():
    guidance, operator, _ = _run({"engage_at_s": 1.0, "reengage": True})
    assert guidance.gstate == "ENGAGED"
    assert guidance.engage_calls == 2
    assert operator.disengagements == 1 and operator.wants_engaged


def test_operator_retries_until_first_engaged():
    """Before the first engagement, refusals (drivers not ready) are retried."""
    ctx = Context.simulated()

    class Refusing(FakeGuidance):
        def _engage(self, request):
            self.engage_calls += 1
            if self.engage_calls < 3:
                return carma_msgs.SetGuidanceEngaged.Response(success=False, message="not ready")
            return super()._engage(request)

    guidance = ctx.add_node(Refusing, "guidance", "/veh1/guidance")
    ctx.add_node(SimOperatorNode, "operator", "/veh1/ui", {"engage_at_s": 0.5, "retry_period_s": 0.5})
    ctx.spin_until(4.0)
    assert guidance.gstate == "ENGAGED"
    assert guidance.engage_calls == 4  # two refusals, then the third call (counted again by the base)
    ctx.shutdown()


def test_reengage_must_be_a_bool():
    ctx = Context.simulated()
    with pytest.raises(ConfigError, match="reengage"):
        ctx.add_node(SimOperatorNode, "operator", "/veh1/ui", {"reengage": "sometimes"},
                     params_source="scenario.yaml: operator")
    ctx.shutdown()


def test_engage_time_counts_from_the_run_start():
    """On the wall clock now() is Unix time: engage_at_s counts from time_origin_s."""
    ctx = Context.simulated(start_s=1000.0)
    guidance = ctx.add_node(FakeGuidance, "guidance", "/veh1/guidance")
    operator = ctx.add_node(SimOperatorNode, "operator", "/veh1/ui", {"engage_at_s": 5.0})
    ctx.spin_until(1004.5)
    assert guidance.gstate == "ACTIVE"
    ctx.spin_until(1006.5)
    assert guidance.gstate == "ENGAGED" and 5.0 <= operator.engaged_at_s <= 6.0
    ctx.shutdown()
