"""The lockstep timeout's rule (services/simulator/timeout.py): which missing commands hold
the world, and which robots take no new step."""

from services.simulator.timeout import bases_uncommanded, consequence, described, silent_agents


def test_a_missing_com_command_holds_the_world() -> None:
    assert bases_uncommanded([("com_cmd", 2)])
    assert bases_uncommanded([("arm_cmd", 1), ("com_cmd", 1)])


def test_missing_arm_commands_alone_step_on_and_end_their_robots_steps() -> None:
    missing = [("arm_cmd", 2)]
    assert not bases_uncommanded(missing)
    assert silent_agents(missing) == {2}
    assert silent_agents([("com_cmd", 1), ("com_cmd", 2)]) == set()


def test_the_missing_commands_are_named_for_the_error_topic() -> None:
    assert described([("com_cmd", 1), ("arm_cmd", 2)]) == "com_cmd 1, arm_cmd 2"
    assert consequence([("com_cmd", 1), ("arm_cmd", 2)]) == "holding still"
    assert "no new step" in consequence([("arm_cmd", 2)])
