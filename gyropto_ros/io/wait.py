"""A lean ``spin_once`` for a loop that owns its thread: reused rcl wait sets, every queued message taken.

rclpy's ``SingleThreadedExecutor.spin_once`` rebuilds its wait set and generators on every call (about 170 µs
in the Jazzy wheels even when nothing is ready; docs/benchmarks.md). ``SubscriptionPump`` serves a fixed set
of subscriptions (the simulator's and the recorder's loops); ``NodePump`` serves a whole node
(subscriptions, timers, services, guard conditions, QoS event handlers) as the spin of the controller and
wave nodes. Both make the calls the executor makes (``WaitSet``, ``add_*``, ``wait``, ``get_ready_entities``,
``take_message``, ``call_timer``, ``service_take_request``), which are rclpy internals:
``rclpy_internals_problems()`` names any that the installed rclpy lacks, and ``node_pump`` /
``subscription_pump`` then fall back to rclpy's executor (``ExecutorPump``), slower but public.
``RCLPY_CHECKED`` is the rclpy release these internals were checked against (requirements.txt pins it).

A ``StopRequest`` (io/stop.py) given to a pump puts its guard condition in the wait set: SIGINT, SIGTERM or SIGHUP
wakes the wait at once and the pump raises ``StopRequested`` between callbacks, never inside one.
"""

from __future__ import annotations

import inspect
import time
from typing import Sequence

from rclpy.executors import ExternalShutdownException
from rclpy.subscription import Subscription

RCLPY_CHECKED = "7.1.6"

# the rclpy internals the pumps use, by owner: a changed rclpy that lacks one is caught by
# rclpy_internals_problems() (and by test/test_sim_wait.py, which fails naming it)
_WAIT_SET_METHODS = ("clear_entities", "add_subscription", "add_guard_condition", "add_timer", "add_service",
                     "wait", "get_ready_entities", "is_ready")
_HANDLE_METHODS = {
    "rclpy.subscription.Subscription": ("take_message",),
    "rclpy.timer.Timer": ("is_timer_ready", "call_timer"),
    "rclpy.service.Service": ("service_take_request",),
}


def installed_rclpy_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    for dist in ("ros-jazzy-rclpy", "rclpy"):
        try:
            return version(dist)
        except PackageNotFoundError:
            continue
    return "unknown"


def rclpy_internals_problems() -> list[str]:
    """What the pumps need from rclpy and the installed rclpy lacks (empty: the lean pumps can run)."""
    problems = []
    try:
        from rclpy.impl.implementation_singleton import rclpy_implementation as impl
    except ImportError as exc:
        return [f"rclpy.impl.implementation_singleton.rclpy_implementation: {exc}"]
    for name in ("WaitSet", "Subscription", "Timer", "Service", "GuardCondition"):
        if not hasattr(impl, name):
            problems.append(f"rclpy_implementation.{name} is missing")
    wait_set = getattr(impl, "WaitSet", None)
    for method in _WAIT_SET_METHODS:
        if wait_set is not None and not hasattr(wait_set, method):
            problems.append(f"rclpy_implementation.WaitSet.{method} is missing")
    for owner, methods in _HANDLE_METHODS.items():
        cls = getattr(impl, owner.rsplit(".", 1)[1], None)
        for method in methods:
            if cls is not None and not hasattr(cls, method):
                problems.append(f"rclpy_implementation.{owner.rsplit('.', 1)[1]}.{method} (handle of {owner}) "
                                "is missing")
    if not (hasattr(Subscription, "CallbackType") and hasattr(Subscription.CallbackType, "WithMessageInfo")):
        problems.append("rclpy.subscription.Subscription.CallbackType.WithMessageInfo is missing")
    from rclpy.node import Node
    from rclpy.waitable import Waitable

    for attr in ("subscriptions", "timers", "guards", "services", "waitables", "clients"):
        if not hasattr(Node, attr):
            problems.append(f"rclpy.node.Node.{attr} is missing")
    for method in ("get_num_entities", "add_to_wait_set", "is_ready", "take_data", "execute"):
        if not hasattr(Waitable, method):
            problems.append(f"rclpy.waitable.Waitable.{method} is missing")
    # instance attributes set in Subscription.__init__: its source is the only place they show
    try:
        source = inspect.getsource(Subscription)
    except (OSError, TypeError):
        source = ""
    for attr in ("msg_type", "raw", "_callback_type", "callback"):
        if f"self.{attr} =" not in source:
            problems.append(f"rclpy.subscription.Subscription.{attr} is no longer set in __init__")
    return problems


_LEAN: bool | None = None


def lean_pumps_available() -> bool:
    """True when the installed rclpy has every internal the lean pumps use (checked once per process)."""
    global _LEAN
    if _LEAN is None:
        _LEAN = not rclpy_internals_problems()
    return _LEAN


def _impl():
    from rclpy.impl.implementation_singleton import rclpy_implementation

    return rclpy_implementation


class SubscriptionPump:
    """Waits on a fixed list of subscriptions (and the stop request's guard condition) in one reused wait set.
    Given ``node``, it also answers that node's services (``ServicePoll``) every ``cold_period`` [s]."""

    def __init__(self, context, subscriptions: Sequence[Subscription], stop=None, node=None,
                 cold_period: float = 0.05):
        self._context = context
        self._subscriptions = list(subscriptions)
        self._stop = stop
        self._services = ServicePoll(node) if node is not None else None
        self.cold_period = cold_period
        self._next_cold = 0.0
        guards = 1 if stop is not None and stop.guard is not None else 0
        self._wait_set = _impl().WaitSet(len(self._subscriptions), guards, 0, 0, 0, 0, context.handle)

    def _check(self) -> None:
        if self._stop is not None:
            self._stop.check()
        if not self._context.ok():
            raise ExternalShutdownException()

    def spin_once(self, timeout: float) -> int:
        """Wait up to ``timeout`` [s] for messages, run the callbacks of all that are queued; returns how
        many. Raises StopRequested (SIGINT/SIGTERM/SIGHUP) or ExternalShutdownException (context shut down)."""
        self._check()
        handled = 0
        if self._services is not None:
            now = time.monotonic()
            if now >= self._next_cold:
                self._next_cold = now + self.cold_period
                handled += self._services.poll()
            timeout = min(timeout, max(self._next_cold - now, 0.0))
        ws = self._wait_set
        with self._context.handle:
            ws.clear_entities()
            for sub in self._subscriptions:
                with sub.handle:
                    ws.add_subscription(sub.handle)
            if self._stop is not None and self._stop.guard is not None:
                with self._stop.guard.handle:
                    ws.add_guard_condition(self._stop.guard.handle)
            ws.wait(max(0, int(timeout * 1e9)))
            ready = ws.get_ready_entities("subscription")
        self._check()
        for sub in self._subscriptions:
            if sub.handle.pointer not in ready:
                continue
            while _take_one(sub):
                handled += 1
        return handled

    def destroy(self) -> None:
        self._wait_set = None
        if self._services is not None:
            self._services.destroy()


class NodePump:
    """A lean ``rclpy.spin`` for one node that owns its thread. The node's entities are re-read on every
    call, so a lifecycle transition that creates or destroys subscriptions and timers is followed.

    Two reused rcl wait sets. The hot one holds the subscriptions, timers and guard conditions and is what the
    thread waits on. The cold one holds the services (parameters, lifecycle) and the QoS event handlers; it is
    polled without waiting once every ``cold_period`` [s], so a service answers within that time (with the
    lifecycle controller's services and event handlers in one set a ``spin_once`` with nothing ready cost
    ~1.5× the hot set alone: docs/benchmarks.md).

    Dispatch: ready waitables, then the subscriptions (one message each per round, round after round until
    all are empty, so two topics interleave as they do under ``SingleThreadedExecutor``), then the timers,
    then guard conditions, then services (request → callback → response). Subscriptions come before timers,
    unlike the executor: a watchdog timer that fell due while its node was stalled must see the measurements
    that already arrived, not declare them missing. The stop request's guard condition (or, without one,
    rclpy's signal-handler guard condition) is in the hot set: a signal wakes the wait at once. Clients and
    coroutine callbacks that wait on futures are not supported (none of our nodes has them): a node with
    clients is refused.
    """

    def __init__(self, node, cold_period: float = 0.05, stop=None):
        if list(node.clients):
            raise ValueError(f"NodePump: node {node.get_name()} has service clients, which it does not serve")
        self._node = node
        self._context = node.context
        self._stop = stop
        self._own_guard = None
        if stop is not None and stop.guard is not None:
            self._wake = stop.guard
        else:
            from rclpy.signals import SignalHandlerGuardCondition

            self._wake = self._own_guard = SignalHandlerGuardCondition(self._context)
        self._sets: dict[str, tuple[tuple[int, ...], object]] = {}
        self._services = ServicePoll(node)
        self.cold_period = cold_period
        self._next_cold = 0.0

    def destroy(self) -> None:
        """Free the wait sets and our guard condition, before the node's entities are destroyed (the executor's
        wait sets never outlive a wait; ours must not outlive the entities they pointed to)."""
        self._sets.clear()
        self._services.destroy()
        if self._own_guard is not None:
            self._own_guard.destroy()
            self._own_guard = None

    def spin(self) -> None:
        """Serve the node until a stop is requested (StopRequested) or the context is shut down
        (ExternalShutdownException)."""
        try:
            while True:
                self.spin_once(1.0)
        finally:
            self.destroy()

    def _check(self) -> None:
        if self._stop is not None:
            self._stop.check()
        if not self._context.ok():
            raise ExternalShutdownException()

    def _wait_set(self, name: str, counts: tuple[int, ...]):
        """The reused wait set ``name`` sized for ``counts`` (subs, guards, timers, clients, services, events)."""
        have = self._sets.get(name)
        if have is None or have[0] != counts:
            have = (counts, _impl().WaitSet(*counts, self._context.handle))
            self._sets[name] = have
        return have[1]

    def spin_once(self, timeout: float) -> int:
        """Wait up to ``timeout`` [s] for work, do all that is ready; returns the number of callbacks run."""
        self._check()
        node = self._node
        handled = 0
        now = time.monotonic()
        if now >= self._next_cold:
            self._next_cold = now + self.cold_period
            handled += self._services.poll()
            self._check()
        subs, timers, guards = list(node.subscriptions), list(node.timers), list(node.guards)
        ws = self._wait_set("hot", (len(subs), len(guards) + 1, len(timers), 0, 0, 0))
        timeout = max(0.0, min(timeout, self._next_cold - time.monotonic()))
        with self._context.handle:
            ws.clear_entities()
            for entity, add in ((subs, ws.add_subscription), (timers, ws.add_timer),
                                (guards + [self._wake], ws.add_guard_condition)):
                for e in entity:
                    with e.handle:
                        add(e.handle)
            ws.wait(int(timeout * 1e9))
            ready_subs = ws.get_ready_entities("subscription")
            ready_timers = ws.get_ready_entities("timer")
            ready_guards = ws.get_ready_entities("guard_condition")
        self._check()
        pending = [s for s in subs if s.handle.pointer in ready_subs]
        while pending:
            pending = [sub for sub in pending if _take_one(sub)]
            handled += len(pending)
        for tmr in timers:
            if tmr.handle.pointer in ready_timers and tmr.handle.is_timer_ready():
                with tmr.handle:
                    tmr.handle.call_timer()
                _run(tmr.callback())
                handled += 1
        for gc in guards:
            if gc.handle.pointer in ready_guards and gc.callback is not None:
                _run(gc.callback())
                handled += 1
        return handled

class ServicePoll:
    """A node's services (parameters, lifecycle) and QoS event handlers, polled without waiting in a reused rcl
    wait set: request → callback → response. The pumps call ``poll`` every ``cold_period``."""

    def __init__(self, node):
        self._node = node
        self._context = node.context
        self._set: tuple[tuple[int, ...], object] | None = None

    def destroy(self) -> None:
        self._set = None

    def _wait_set(self, counts: tuple[int, ...]):
        if self._set is None or self._set[0] != counts:
            self._set = (counts, _impl().WaitSet(*counts, self._context.handle))
        return self._set[1]

    def poll(self) -> int:
        """Serve what is ready; returns the number of callbacks run."""
        services, waitables = list(self._node.services), list(self._node.waitables)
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
        ws = self._wait_set((n_subs, n_guards, n_timers, 0, n_services, n_events))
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


class ExecutorPump:
    """The public fallback: rclpy's ``SingleThreadedExecutor`` behind the pumps' interface, for an rclpy whose
    internals changed. The stop request is polled (every ``poll`` s at most) instead of waking the wait."""

    def __init__(self, node, stop=None, poll: float = 0.05):
        from rclpy.executors import SingleThreadedExecutor

        self._node = node
        self._stop = stop
        self._poll = poll
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(node)

    def _check(self) -> None:
        if self._stop is not None:
            self._stop.check()
        if not self._node.context.ok():
            raise ExternalShutdownException()

    def spin_once(self, timeout: float) -> int:
        self._check()
        self._executor.spin_once(timeout_sec=min(max(timeout, 0.0), self._poll))
        self._check()
        return 0

    def spin(self) -> None:
        try:
            while True:
                self.spin_once(1.0)
        finally:
            self.destroy()

    def destroy(self) -> None:
        if self._executor is not None:
            self._executor.remove_node(self._node)
            self._executor.shutdown()
            self._executor = None


def node_pump(node, stop=None, lean: bool | None = None):
    """``NodePump`` when the installed rclpy has the internals it uses (``lean`` None: checked), else the
    executor fallback (logged once on the node)."""
    if lean is None:
        lean = lean_pumps_available()
    if lean:
        return NodePump(node, stop=stop)
    problems = rclpy_internals_problems()
    if problems:
        node.get_logger().warning(f"rclpy {installed_rclpy_version()} lacks internals that io/wait.py uses (checked "
                                  f"against rclpy {RCLPY_CHECKED}): spinning with rclpy's executor "
                                  f"({'; '.join(problems)})")
    return ExecutorPump(node, stop=stop)


def subscription_pump(node, subscriptions: Sequence[Subscription], stop=None, lean: bool | None = None):
    """``SubscriptionPump`` over ``subscriptions`` of ``node`` that answers the node's services too, or the
    executor fallback (it serves the whole node) when the internals are missing."""
    if lean is None:
        lean = lean_pumps_available()
    if lean:
        return SubscriptionPump(node.context, subscriptions, stop=stop, node=node)
    return node_pump(node, stop=stop, lean=False)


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
