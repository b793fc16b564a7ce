"""A lean ``spin_once`` for a loop that owns its thread: wait on a fixed set of subscriptions, take every
queued message and run the callbacks.

Why: rclpy's ``SingleThreadedExecutor.spin_once`` rebuilds its wait set and generators on every call. That
costs about 170 µs in the Jazzy wheels even when nothing is ready, measured here. The simulator's lockstep
loop makes at least two such calls per control period. ``SubscriptionPump`` reuses one rcl wait set.
Each wake-up drains all the messages queued on a ready subscription. The calls are the same ones the
executor makes: ``WaitSet``, ``add_subscription``, ``wait``, ``get_ready_entities``, ``take_message``.
``SubscriptionPump`` only serves subscriptions (the simulator's and the recorder's loops); ``NodePump``
serves a whole node (subscriptions, timers, services, guard conditions, QoS event handlers) the
same way, for the controller and wave nodes' ``spin``.
"""

from __future__ import annotations

import time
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
            while self._context.ok() and _take_one(sub):
                handled += 1
        return handled


class NodePump:
    """A lean ``rclpy.spin`` for one node that owns its thread: subscriptions, timers, services, guard
    conditions and waitables (QoS event handlers) of the node. The node's entities are re-read on every
    call, so a lifecycle transition that creates or destroys subscriptions and timers is followed.

    Two reused rcl wait sets. The hot one holds the subscriptions, timers and guard conditions and is what the
    thread waits on. The cold one holds the services (parameters, lifecycle) and the QoS event handlers; it
    is polled without waiting once every ``cold_period`` [s], so a service answers within that time. Why:
    with the lifecycle controller's 12 services and 14 event handlers in one set, a ``spin_once`` with
    nothing ready cost 150 µs; with the hot set alone 97-107 µs (measured in process). Of that, the rcl wait
    itself is ~87 µs on this machine whatever the set holds (one timer or three subscriptions, timeout 0):
    the middleware's floor per wake-up, paid two to three times per control period.

    Dispatch is the executor's: ready waitables, then timers, then the subscriptions (one message each per
    round, round after round until all are empty, so two topics interleave as they do under
    ``SingleThreadedExecutor``), then guard conditions, then services (request → callback → response). The
    rclpy signal-handler guard condition is in the hot set: SIGINT wakes the wait at once. Clients and
    coroutine callbacks that wait on futures are not supported (none of our nodes has them): a node with
    clients is refused.
    """

    def __init__(self, node, cold_period: float = 0.05):
        from rclpy.signals import SignalHandlerGuardCondition

        if list(node.clients):
            raise ValueError(f"NodePump: node {node.get_name()} has service clients, which it does not serve")
        self._node = node
        self._context = node.context
        self._sigint = SignalHandlerGuardCondition(self._context)
        self._sets: dict[str, tuple[tuple[int, ...], object]] = {}
        self.cold_period = cold_period
        self._next_cold = 0.0

    def destroy(self) -> None:
        """Free the wait sets and the SIGINT guard condition: before the node's entities are destroyed (the
        executor's wait sets never outlive a wait; ours must not outlive the entities they pointed to)."""
        self._sets.clear()
        if self._sigint is not None:
            self._sigint.destroy()
            self._sigint = None

    def spin(self) -> None:
        """Serve the node until the context is shut down (SIGINT), then raise ExternalShutdownException."""
        try:
            while True:
                self.spin_once(1.0)
        finally:
            self.destroy()

    def _wait_set(self, name: str, counts: tuple[int, ...]):
        """The reused wait set ``name`` sized for ``counts`` (subs, guards, timers, clients, services, events)."""
        have = self._sets.get(name)
        if have is None or have[0] != counts:
            have = (counts, _rclpy.WaitSet(*counts, self._context.handle))
            self._sets[name] = have
        return have[1]

    def spin_once(self, timeout: float) -> int:
        """Wait up to ``timeout`` [s] for work, do all that is ready; returns the number of callbacks run."""
        if not self._context.ok():
            raise ExternalShutdownException()
        node = self._node
        handled = 0
        now = time.monotonic()
        if now >= self._next_cold:
            self._next_cold = now + self.cold_period
            handled += self._serve_cold(list(node.services), list(node.waitables))
        subs, timers, guards = list(node.subscriptions), list(node.timers), list(node.guards)
        ws = self._wait_set("hot", (len(subs), len(guards) + 1, len(timers), 0, 0, 0))
        timeout = max(0.0, min(timeout, self._next_cold - time.monotonic()))
        with self._context.handle:
            ws.clear_entities()
            for entity, add in ((subs, ws.add_subscription), (timers, ws.add_timer),
                                (guards + [self._sigint], ws.add_guard_condition)):
                for e in entity:
                    with e.handle:
                        add(e.handle)
            ws.wait(int(timeout * 1e9))
            if not self._context.ok():
                raise ExternalShutdownException()
            ready_subs = ws.get_ready_entities("subscription")
            ready_timers = ws.get_ready_entities("timer")
            ready_guards = ws.get_ready_entities("guard_condition")
        for tmr in timers:
            if tmr.handle.pointer in ready_timers and tmr.handle.is_timer_ready():
                with tmr.handle:
                    tmr.handle.call_timer()
                _run(tmr.callback())
                handled += 1
        pending = [s for s in subs if s.handle.pointer in ready_subs]
        while pending:
            pending = [sub for sub in pending if _take_one(sub)]
            handled += len(pending)
        for gc in guards:
            if gc.handle.pointer in ready_guards and gc.callback is not None:
                _run(gc.callback())
                handled += 1
        return handled

    def _serve_cold(self, services, waitables) -> int:
        """Poll (no wait) the services and QoS event handlers; run what is ready."""
        if not services and not waitables:
            return 0
        n_services, n_events, n_subs, n_guards, n_timers = len(services), 0, 0, 0, 0
        for w in waitables:
            n = w.get_num_entities()
            n_subs += n.num_subscriptions
            n_guards += n.num_guard_conditions
            n_timers += n.num_timers
            n_services += n.num_services
            n_events += n.num_events
        ws = self._wait_set("cold", (n_subs, n_guards, n_timers, 0, n_services, n_events))
        with self._context.handle:
            ws.clear_entities()
            for srv in services:
                with srv.handle:
                    ws.add_service(srv.handle)
            for w in waitables:
                w.add_to_wait_set(ws)
            ws.wait(0)
            ready_services = ws.get_ready_entities("service")
            ready_waitables = [w for w in waitables if w.is_ready(ws)]
        handled = 0
        for w in ready_waitables:
            _run(w.execute(w.take_data()))
            handled += 1
        for srv in services:
            if srv.handle.pointer not in ready_services:
                continue
            with srv.handle:
                request, header = srv.handle.service_take_request(srv.srv_type.Request)
            if header is None:
                continue
            srv.send_response(_run(srv.callback(request, srv.srv_type.Response())), header)
            handled += 1
        return handled


def _take_one(sub: Subscription) -> bool:
    """Take one queued message of ``sub`` and run its callback (with the message info if it asks for it);
    False when the queue is empty."""
    with sub.handle:
        taken = sub.handle.take_message(sub.msg_type, sub.raw)
    if taken is None:
        return False
    if sub._callback_type is Subscription.CallbackType.WithMessageInfo:
        _run(sub.callback(*taken))
    else:
        _run(sub.callback(taken[0]))
    return True


def _run(result):
    """A callback's result; a coroutine (an ``async def`` callback or a waitable's ``execute``) is run to its
    end here, which works for coroutines that never wait on a future."""
    if hasattr(result, "send"):
        try:
            while True:
                result.send(None)
        except StopIteration as done:
            return done.value
    return result
