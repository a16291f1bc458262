"""InstructionBoard: ids, answers, expiry (transport-free)."""

from __future__ import annotations

from carma.guidance.instructions import InstructionBoard


def test_ids_are_unique_and_each_is_answered_once() -> None:
    board = InstructionBoard()
    a = board.issue("take control", 3, "/veh1/guidance/guidance", 10.0)
    b = board.issue("lane change gave up", 0, "/veh1/guidance/guidance", 11.0)
    assert 0 < a < b and [p.id for p in board.pending] == [a, b]
    ok, message, pending = board.answer(b, False, 12.5)
    assert ok and "declined" in message and pending.text == "lane change gave up"
    assert board.answer(b, True, 13.0)[0] is False
    assert board.answer(99, True, 13.0)[0] is False
    assert board.answer(a, True, 14.0)[:1] == (True,)
    assert (board.acknowledged, board.declined, board.response_times_s) == (1, 1, [1.5, 4.0])


def test_an_old_instruction_stops_waiting() -> None:
    board = InstructionBoard(expire_s=60.0)
    ident = board.issue("take control", 3, "g", 0.0)
    ok, message, _ = board.answer(ident, True, 61.0)
    assert not ok and "expired" in message and board.expired == 1 and not board.pending
