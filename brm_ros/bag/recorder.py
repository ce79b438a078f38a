"""Record live topics into a :class:`~brm_ros.bag.writer.BagWriter` (needs rclpy).

The recorder asks the ROS graph for each topic's type and for the QoS its
publishers offer, subscribes with a profile that hears all of them (reliable
and transient local only when every publisher is, so latched messages such as
a ``/map`` are received too), stores the offered profiles with the topic, and
writes every message as raw CDR with its receive time from the node's clock.
Topics that appear later are picked up by a periodic graph check.
"""
from __future__ import annotations

import logging
import threading
from typing import Iterable

from rclpy.node import Node
from rclpy.qos import QoSProfile

from .errors import BagError, MessageTypeError
from .qos import profile_from_rclpy
from .ros_qos import subscription_qos_for
from .typenames import import_message_class, normalize_type_name
from .writer import BagWriter, validate_topic_name

_LOG = logging.getLogger(__name__)


def _is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


class Recorder:
    """Subscribes to topics and writes what arrives.

    Spin ``node`` (in any executor) for messages to arrive; call :meth:`stop`
    before closing the writer.

    Parameters
    ----------
    node : rclpy.node.Node
        Node to subscribe with.
    writer : BagWriter
        Open bag to write into.
    topics : iterable of str, optional
        Topics to record (relative names are resolved against the node's
        namespace).  None records every topic with a publisher, except hidden
        ones (a name component starting with ``_``) unless ``include_hidden``.
    include_hidden : bool
        With ``topics=None``, also record hidden topics.
    exclude : iterable of str
        Topics never to record.
    discovery_period_s : float
        How often the graph is checked for new topics and publishers.
    depth : int
        Subscription history depth (at least the publishers' depths).  The
        rclpy executor takes a few thousand messages per second; a burst
        larger than the history is lost, as with any keep-last subscriber, so
        the default is generous.  Memory is only used by messages waiting to
        be taken.
    """

    def __init__(self, node: Node, writer: BagWriter, topics: Iterable[str] | None = None, *,
                 include_hidden: bool = False, exclude: Iterable[str] = (),
                 discovery_period_s: float = 0.5, depth: int = 1000) -> None:
        if not discovery_period_s > 0:
            raise BagError(f"discovery_period_s must be positive, got {discovery_period_s!r}")
        if isinstance(topics, str):
            topics = [topics]
        self._node = node
        self._writer = writer
        self._requested = None if topics is None else [self._resolve(t) for t in topics]
        self._exclude = {self._resolve(t) for t in exclude}
        self._include_hidden = include_hidden
        self._depth = max(int(depth), 1)
        self._subscriptions: dict = {}
        self._recorded: list[str] = []
        self._skipped: set[str] = set()
        self._lock = threading.Lock()
        self._stopped = False
        self._write_failed = False
        self._received = 0
        self.discover()
        self._timer = node.create_timer(discovery_period_s, self.discover)

    def _resolve(self, topic: str) -> str:
        if not isinstance(topic, str) or not topic:
            raise BagError(f"{topic!r} is not a topic name")
        try:
            resolved = self._node.resolve_topic_name(topic)
        except Exception as exc:  # rclpy raises its own InvalidTopicNameException etc.
            raise BagError(f"{topic!r} is not a valid topic name: {exc}") from exc
        return validate_topic_name(resolved)

    # -- state -------------------------------------------------------------
    @property
    def topics(self) -> list[str]:
        """Topics subscribed so far (still listed after :meth:`stop`)."""
        with self._lock:
            return sorted(self._recorded)

    @property
    def missing_topics(self) -> list[str]:
        """Requested topics not (yet) subscribed."""
        if self._requested is None:
            return []
        with self._lock:
            return [t for t in self._requested if t not in self._recorded]

    @property
    def message_count(self) -> int:
        """Messages received and written."""
        return self._received

    # -- discovery ---------------------------------------------------------
    def discover(self) -> list[str]:
        """Subscribe to requested topics that now have publishers; returns the new ones."""
        if self._stopped:
            return []
        graph = dict(self._node.get_topic_names_and_types())
        candidates = self._requested if self._requested is not None else sorted(graph)
        added = []
        for topic in candidates:
            if topic in self._subscriptions or topic in self._skipped or topic in self._exclude:
                continue
            if self._requested is None and not self._include_hidden and _is_hidden(topic):
                continue
            types = graph.get(topic)
            if not types:
                continue
            if self._subscribe(topic, types):
                added.append(topic)
        return added

    def _skip(self, topic: str, reason: str) -> None:
        self._skipped.add(topic)
        _LOG.warning("not recording %s: %s", topic, reason)

    def _subscribe(self, topic: str, types: list[str]) -> bool:
        if len(types) > 1:
            self._skip(topic, f"publishers disagree on its type ({', '.join(types)})")
            return False
        try:
            type_name = normalize_type_name(types[0])
            message_class = import_message_class(type_name)
        except MessageTypeError as exc:
            self._skip(topic, str(exc))
            return False
        publishers = self._node.get_publishers_info_by_topic(topic)
        if not publishers:
            return False  # only subscribers so far: wait until a publisher says what it offers
        offered: list[QoSProfile] = [info.qos_profile for info in publishers]
        type_hash = None
        raw_hash = getattr(publishers[0], "topic_type_hash", None)
        if raw_hash is not None and str(raw_hash).startswith("RIHS"):
            type_hash = str(raw_hash)
        try:
            self._writer.add_topic(topic, type_name, qos=[profile_from_rclpy(q) for q in offered],
                                   type_hash=type_hash)
        except BagError as exc:
            self._skip(topic, str(exc))
            return False
        depth = max([self._depth] + [int(q.depth) for q in offered])
        subscription = self._node.create_subscription(
            message_class, topic, lambda data, name=topic: self._on_message(name, data),
            subscription_qos_for(offered, depth), raw=True)
        with self._lock:
            self._subscriptions[topic] = subscription
            self._recorded.append(topic)
        _LOG.info("recording %s (%s)", topic, type_name)
        return True

    def _on_message(self, topic: str, data: bytes) -> None:
        if self._stopped:
            return
        stamp_ns = self._node.get_clock().now().nanoseconds
        try:
            self._writer.write_serialized(topic, data, stamp_ns)
        except BagError as exc:
            if not self._write_failed:
                self._write_failed = True
                _LOG.error("cannot write message on %s: %s", topic, exc)
            return
        with self._lock:
            self._received += 1

    def stop(self) -> None:
        """Stop recording: destroy the timer and subscriptions.  Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        self._node.destroy_timer(self._timer)
        with self._lock:
            subscriptions, self._subscriptions = self._subscriptions, {}
        for subscription in subscriptions.values():
            self._node.destroy_subscription(subscription)


def record(node: Node, topics: list[str] | None, writer: BagWriter, **options) -> Recorder:
    """Start recording ``topics`` (None: all) from ``node`` into ``writer``.

    Returns the :class:`Recorder`; spin the node for messages to be written and
    call :meth:`Recorder.stop` when done.  ``options`` go to :class:`Recorder`.
    """
    return Recorder(node, writer, topics, **options)
