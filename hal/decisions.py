"""Where a controller may report its decisions (for logs and replay comparisons).

A learning controller that wants its choices recorded accepts an optional sink and calls it
once per decision; with no sink it does nothing::

    class Learner:
        decision_sink: DecisionSink | None = None

        def step(self, now: float) -> None:
            ...
            if self.decision_sink is not None:
                self.decision_sink.decision(self.robot.name, now, state=s, behaviour=b,
                                            td_error=delta, reward=r, q={"s3/avoid": q})

Fields are free-form but must be JSON-like: numbers, strings, bools, None, lists/tuples,
dicts with string keys, numpy scalars and arrays. :class:`hal.recorder.Recorder` is a sink;
the tool attaches it with :func:`attach_decision_sink`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class DecisionSink(Protocol):
    def decision(self, robot_name: str, t: float, **fields: Any) -> None:
        """Record one decision of ``robot_name``'s controller at time ``t`` (s)."""
        ...


def attach_decision_sink(controller: Any, sink: DecisionSink) -> bool:
    """Give ``sink`` to a controller that declares a ``decision_sink`` attribute; returns
    whether it did (controllers without one are left alone)."""
    if not hasattr(controller, "decision_sink"):
        return False
    controller.decision_sink = sink
    return True
