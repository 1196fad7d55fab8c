"""Where the project's servers listen: loopback unless told otherwise, the ``--host`` option's
type, and the warning said when a page listens beyond this machine."""

from __future__ import annotations

import argparse
import ipaddress

#: Where every server of the project listens unless told otherwise.
LOOPBACK = "127.0.0.1"


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an IP address or ``localhost``) can only be reached from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def is_wildcard(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_unspecified
    except ValueError:
        return False


def host_address(text: str) -> str:
    """argparse type of ``--host``: an IP address of this machine to listen on (``localhost``: 127.0.0.1)."""
    if text == "localhost":
        return LOOPBACK
    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"'{text}' is not an IP address (127.0.0.1: this machine only, the default; 0.0.0.0: every interface; or one of this machine's addresses)"
        ) from None


def open_warning(host: str, *, drives: bool) -> str:
    """The one line said when a session listens beyond this machine."""
    where = "every interface" if is_wildcard(host) else host
    text = f"warning: --host {host}: the page listens on {where}; anyone who can reach it can see the scene"
    return text + (" (moving the arm still needs the token in the URL)" if drives else "")


def url_host(host: str) -> str:
    """The host part of a URL for a server listening on ``host``."""
    if is_wildcard(host):
        return LOOPBACK
    return f"[{host}]" if ":" in host else host
