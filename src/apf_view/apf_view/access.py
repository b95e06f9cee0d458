"""Who may press the page's buttons: the bind address, the token, the request's origin. Pure."""
from __future__ import annotations

import hmac
from dataclasses import dataclass
from urllib.parse import urlsplit

# The buttons, each calling one std_srvs/Trigger service (the parameter naming it).
ACTIONS = ('pause', 'resume', 'estop', 'clear_estop')


@dataclass(frozen=True)
class Decision:
    """The answer to a button request: allowed, or refused with the reason."""

    allowed: bool
    reason: str = ''


@dataclass(frozen=True)
class AccessPolicy:
    """The buttons' rule.

    On loopback without a token anyone on this machine may press them. With a token every
    request must carry it. Open to the network without a token the page is read-only: nothing on
    the network can move or stop the robot through it.

    Args:
        token: the secret from the command line ('' for none).
        loopback_only: the page is bound to a loopback address.
    """

    token: str
    loopback_only: bool

    @property
    def controls_enabled(self) -> bool:
        """Whether any request can be allowed at all."""
        return self.loopback_only or bool(self.token)

    @property
    def token_required(self) -> bool:
        """Whether requests must carry the token."""
        return bool(self.token)

    def check(self, action: str, given_token: str | None) -> Decision:
        """Whether a request for ``action`` with ``given_token`` may call its service."""
        if action not in ACTIONS:
            return Decision(False, f'unknown action {action!r}: one of {", ".join(ACTIONS)}')
        if not self.controls_enabled:
            return Decision(False, 'read-only: the page is open to the network without a token '
                                   '(start it with view_token:=SECRET to enable the buttons)')
        if self.token and not hmac.compare_digest((given_token or '').encode(),
                                                  self.token.encode()):
            return Decision(False, 'refused: missing or wrong token (open the page as '
                                   'http://HOST:PORT/?token=SECRET)')
        return Decision(True)


def same_origin(origin: str | None, host: str | None) -> bool:
    """Whether a WebSocket handshake comes from the page itself (or from a non-browser client).

    Browsers send ``Origin`` on every WebSocket handshake; another web site open in the same
    browser must not be able to drive the robot through the page's socket.
    """
    if origin is None:
        return True          # not a browser (curl, a test client): the token rule still applies
    if host is None:
        return False
    return urlsplit(origin).netloc.lower() == host.lower()
