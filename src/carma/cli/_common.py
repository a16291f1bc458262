"""Helpers shared by CLI verbs that talk to a running system over Zenoh."""

from __future__ import annotations

import argparse

from carma.core.transport.zenoh import DEFAULT_HUB


def add_connect_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--connect", default=DEFAULT_HUB, metavar="ENDPOINT",
                        help=f"Zenoh endpoint of the running system (default {DEFAULT_HUB})")
    parser.add_argument("--prefix", default="", help="Zenoh key prefix of the system (default none)")


def open_transport(args: argparse.Namespace):
    """A Zenoh session that joins the system as a client (it never becomes the hub).

    Raises a one-line :class:`NoSystemAt` when nothing runs at the endpoint."""
    from carma.core.errors import NoSystemAt
    from carma.core.transport.zenoh import ZenohTransport
    try:
        return ZenohTransport(connect=[args.connect], mode="client", prefix=args.prefix)
    except NoSystemAt:
        raise NoSystemAt(f"no CARMA system at {args.connect}; start one with 'carma launch FILE' or "
                         f"'carma sim run NAME --realtime --transport zenoh', or pass --connect ENDPOINT") from None


def open_context(args: argparse.Namespace):
    from carma.core.context import Context
    transport = open_transport(args)
    return Context.realtime(transport=transport, rosout=False)
