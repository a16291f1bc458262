"""Operator instructions that wait for an answer (the seed's Operator UI: "instructions with
acknowledge buttons").

Guidance publishes every instruction on ``/<veh>/ui/instructions``; an ``ACK_REQUIRED`` one gets
an id and names the service that answers it (``guidance/acknowledge_instruction``,
``carma_msgs/AcknowledgeInstruction``).  :class:`InstructionBoard` is the transport-free
bookkeeping: ids, what awaits an answer, the answers and how long the operator took.  An
instruction not answered within ``expire_s`` stops waiting (it is counted as expired), so a
stale take-over request cannot be acknowledged an hour later.  :class:`OperatorChannel` is the
guidance node's side: the instruction topic and the acknowledgement service.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from carma import msgs
from carma.guidance.plugins.services import InstructionAction, InstructionType
from carma.msgs import carma_msgs

__all__ = ["Pending", "InstructionBoard", "OperatorChannel"]


@dataclass(frozen=True, slots=True)
class Pending:
    """An instruction waiting for the operator."""

    id: int
    text: str
    action: int
    source: str
    issued_s: float


@dataclass
class InstructionBoard:
    """Ids and answers of the instructions that require one (time passed in)."""

    expire_s: float = 300.0
    _next_id: int = 1
    _pending: dict[int, Pending] = field(default_factory=dict)
    acknowledged: int = 0
    declined: int = 0
    expired: int = 0
    #: seconds from issue to answer, per answered instruction (the report's response times)
    response_times_s: list[float] = field(default_factory=list)

    def issue(self, text: str, action: int, source: str, now_s: float) -> int:
        """Register an instruction that requires an answer; returns its id (> 0)."""
        self.expire(now_s)
        ident = self._next_id
        self._next_id += 1
        self._pending[ident] = Pending(ident, text, int(action), source, now_s)
        return ident

    def answer(self, ident: int, accepted: bool, now_s: float) -> tuple[bool, str, Pending | None]:
        """The operator's answer to instruction ``ident``: (success, message, the instruction)."""
        self.expire(now_s)
        pending = self._pending.pop(int(ident), None)
        if pending is None:
            return False, f"no instruction {ident} awaits an answer (unknown, already answered or expired)", None
        self.response_times_s.append(now_s - pending.issued_s)
        if accepted:
            self.acknowledged += 1
            return True, f"acknowledged instruction {ident}: {pending.text}", pending
        self.declined += 1
        return True, f"declined instruction {ident}: {pending.text}", pending

    def expire(self, now_s: float) -> None:
        """Stop waiting for answers older than ``expire_s``."""
        old = [k for k, p in self._pending.items() if now_s - p.issued_s > self.expire_s]
        for k in old:
            del self._pending[k]
        self.expired += len(old)

    @property
    def pending(self) -> tuple[Pending, ...]:
        """What awaits the operator, oldest first."""
        return tuple(self._pending.values())


class OperatorChannel:
    """Guidance's instructions to the operator (``topic``, UiInstruction) and the service that
    answers the ones requiring it (``<node>/acknowledge_instruction``); bookkeeping in ``board``."""

    def __init__(self, node: Any, topic: str, board: InstructionBoard | None = None) -> None:
        self._node = node
        self.board = board if board is not None else InstructionBoard()
        self._pub = node.create_publisher(carma_msgs.UiInstruction, topic)
        self._service = node.create_service(carma_msgs.AcknowledgeInstruction, "acknowledge_instruction",
                                            self._on_answer)

    def instruct(self, text: str, kind: InstructionType, action: InstructionAction, source: str) -> None:
        """Publish one instruction; an ACK_REQUIRED one gets an id and names the answering service."""
        now = self._node.now()
        ident, service = 0, ""
        if kind is InstructionType.ACK_REQUIRED:
            ident, service = self.board.issue(text, int(action), source, now), self._service.name
        self._pub.publish(carma_msgs.UiInstruction(header=msgs.header(now), type=int(kind), action=int(action),
                                                   source=source, msg=text, id=ident, response_service=service))

    def _on_answer(self, request: Any) -> Any:
        success, message, _ = self.board.answer(int(request.id), bool(request.accepted), self._node.now())
        (self._node.log.info if success else self._node.log.warn)(f"operator: {message}")
        return carma_msgs.AcknowledgeInstruction.Response(success=success, message=message)
