"""A lean ``spin_once`` for a loop that owns its thread: wait on a fixed set of subscriptions, take every
queued message and run the callbacks.

Why: rclpy's ``SingleThreadedExecutor.spin_once`` rebuilds its wait set and generators on every call. That
costs about 170 µs in the Jazzy wheels even when nothing is ready, measured here. The simulator's lockstep
loop makes at least two such calls per control period. ``SubscriptionPump`` reuses one rcl wait set.
Each wake-up drains all the messages queued on a ready subscription. The calls are the same ones the
executor makes: ``WaitSet``, ``add_subscription``, ``wait``, ``get_ready_entities``, ``take_message``.
It only handles message-only callbacks of plain subscriptions: no timers, services or guard conditions.
"""

from __future__ import annotations

from typing import Sequence

from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription


class SubscriptionPump:
    def __init__(self, context, subscriptions: Sequence[Subscription]):
        self._context = context
        self._subscriptions = list(subscriptions)
        self._wait_set = _rclpy.WaitSet(len(self._subscriptions), 0, 0, 0, 0, 0, context.handle)

    def spin_once(self, timeout: float) -> int:
        """Wait up to ``timeout`` [s] for messages, run the callbacks of all that are queued; returns how
        many. Raises ExternalShutdownException once the context is shut down (SIGINT)."""
        if not self._context.ok():
            raise ExternalShutdownException()
        ws = self._wait_set
        with self._context.handle:
            ws.clear_entities()
            for sub in self._subscriptions:
                with sub.handle:
                    ws.add_subscription(sub.handle)
            ws.wait(max(0, int(timeout * 1e9)))
            ready = ws.get_ready_entities("subscription")
        if not self._context.ok():
            raise ExternalShutdownException()
        handled = 0
        for sub in self._subscriptions:
            if sub.handle.pointer not in ready:
                continue
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                sub.callback(taken[0])
                handled += 1
        return handled
