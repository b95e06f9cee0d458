"""The Foxglove WebSocket side: one channel per ROS topic, CDR bytes with ``ros2msg`` schemas.

Uses the official ``foxglove-sdk`` server (subprotocol ``foxglove.sdk.v1``). The server is
read-only: it advertises no client-publish, service or parameter capability, so a Foxglove client
can watch the robot but never command it. Subscriptions are reported to :class:`~.Demand`, so a
ROS topic is only subscribed to while someone watches its channel. No ROS imports.
"""
from __future__ import annotations

import threading
from collections.abc import Callable

import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import ChannelView, Client, ServerListener, WebSocketServer

from apf_view.demand import Demand

SUBPROTOCOL = 'foxglove.sdk.v1'  # what foxglove-sdk 0.30 accepts (checked by the tests)


class FoxgloveBridge:
    """A Foxglove WebSocket server whose channels carry ROS 2 messages as CDR.

    Args:
        host: address to bind.
        port: TCP port (0: any free port; see :attr:`port`).
        demand: told which channels clients subscribe to.
        on_demand_change: called (from a server thread) after a subscription change.
        name: the server name clients show.
    """

    def __init__(self, host: str, port: int, demand: Demand,
                 on_demand_change: Callable[[], None], name: str = 'apf robot') -> None:
        self._ctx = foxglove.Context()
        self._channels: dict[str, Channel] = {}
        self._lock = threading.Lock()
        self._server: WebSocketServer = foxglove.start_server(
            name=name, host=host, port=port, capabilities=[], context=self._ctx,
            server_listener=_Listener(demand, on_demand_change))

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    def advertise(self, topic: str, msg_type: str, schema_text: str) -> None:
        """Offer ``topic`` (``pkg/msg/Type``, complete ``ros2msg`` definition) to clients."""
        with self._lock:
            if topic in self._channels:
                return
            self._channels[topic] = Channel(
                topic, schema=Schema(name=msg_type, encoding='ros2msg',
                                     data=schema_text.encode()),
                message_encoding='cdr', context=self._ctx,
                metadata={'ros_type': msg_type})

    def advertised(self) -> list[str]:
        """Topics offered so far."""
        with self._lock:
            return list(self._channels)

    def publish(self, topic: str, cdr: bytes, log_time_ns: int) -> None:
        """Send one serialized message to the clients subscribed to ``topic``."""
        ch = self._channels.get(topic)
        if ch is not None:
            ch.log(cdr, log_time=log_time_ns)

    def has_subscribers(self, topic: str) -> bool:
        """Whether any client subscribes to ``topic`` now."""
        ch = self._channels.get(topic)
        return ch is not None and ch.has_sinks()

    def stop(self) -> None:
        """Close every connection and the listening socket."""
        self._server.stop()


class _Listener(ServerListener):
    """Subscriptions of the Foxglove clients → :class:`Demand` (called from server threads)."""

    def __init__(self, demand: Demand, on_change: Callable[[], None]) -> None:
        self._demand = demand
        self._on_change = on_change

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        """A client subscribed to a channel."""
        self._demand.foxglove_subscribe(channel.topic, client.id)
        self._on_change()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        """A client unsubscribed from a channel (or disconnected)."""
        self._demand.foxglove_unsubscribe(channel.topic, client.id)
        self._on_change()
