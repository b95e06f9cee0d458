"""Which topics are worth subscribing to right now, and how often images may go out. Pure.

The view must not load the robot when nobody watches: a topic is subscribed only while a
Foxglove client subscribes to its channel, or while a page is open and the page shows it (plus a
few cheap ``always`` topics, e.g. odometry for the driven path). Called from the servers' threads,
so every method takes a lock.
"""
from __future__ import annotations

import threading
from collections.abc import Iterable


class Demand:
    """Topic subscriptions wanted by Foxglove clients and page clients.

    Args:
        always: topics kept subscribed with no viewer.
        page_topics: topics the page shows (subscribed while at least one page is open).
    """

    def __init__(self, always: Iterable[str] = (), page_topics: Iterable[str] = ()) -> None:
        self._lock = threading.Lock()
        self.always = frozenset(always)
        self.page_topics = frozenset(page_topics)
        self._foxglove: dict[str, set[int]] = {}
        self._page_clients = 0

    def foxglove_subscribe(self, topic: str, client_id: int) -> None:
        """A Foxglove client subscribed to ``topic``'s channel."""
        with self._lock:
            self._foxglove.setdefault(topic, set()).add(client_id)

    def foxglove_unsubscribe(self, topic: str, client_id: int) -> None:
        """A Foxglove client unsubscribed (or disconnected)."""
        with self._lock:
            clients = self._foxglove.get(topic)
            if clients is not None:
                clients.discard(client_id)
                if not clients:
                    del self._foxglove[topic]

    def page_opened(self) -> int:
        """A page connected; returns the number of open pages."""
        with self._lock:
            self._page_clients += 1
            return self._page_clients

    def page_closed(self) -> int:
        """A page disconnected; returns the number of open pages."""
        with self._lock:
            self._page_clients = max(0, self._page_clients - 1)
            return self._page_clients

    @property
    def pages_open(self) -> int:
        """Pages connected now."""
        with self._lock:
            return self._page_clients

    def foxglove_wants(self, topic: str) -> bool:
        """Whether any Foxglove client subscribes to ``topic``."""
        with self._lock:
            return topic in self._foxglove

    def wanted(self) -> frozenset[str]:
        """Topics to be subscribed to now."""
        with self._lock:
            page = self.page_topics if self._page_clients else frozenset()
            return self.always | page | frozenset(self._foxglove)


class Throttle:
    """Lets at most ``rate_hz`` events per second through, on average exactly that rate.

    Args:
        rate_hz: the largest rate [Hz].
    """

    def __init__(self, rate_hz: float) -> None:
        self.period_s = 1.0 / rate_hz
        self._next = -float('inf')

    def set_rate(self, rate_hz: float) -> None:
        """Change the rate (takes effect from the next allowed event)."""
        self.period_s = 1.0 / rate_hz

    def due(self, now: float) -> bool:
        """Whether an event at ``now`` would go through (nothing changes)."""
        return now >= self._next

    def allow(self, now: float) -> bool:
        """Whether an event at ``now`` [s, monotonic] goes through."""
        if now < self._next:
            return False
        # Due times advance by the period (no drift); after a long pause restart from now.
        self._next = self._next + self.period_s if now - self._next < self.period_s \
            else now + self.period_s
        return True
