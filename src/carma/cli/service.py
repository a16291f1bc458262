"""``carma service list`` and ``carma service call NAME JSON`` (over Zenoh)."""

from __future__ import annotations

import json

from carma.cli._common import add_connect_argument, open_context
from carma.core.errors import CarmaError


def register(sub) -> None:
    parser = sub.add_parser("service", help="list or call services of a running system")
    verbs = parser.add_subparsers(dest="service_verb", metavar="ACTION", required=True)
    lst = verbs.add_parser("list", help="list services with their types")
    add_connect_argument(lst)
    lst.set_defaults(func=run_list)
    call = verbs.add_parser("call", help="call a service with a JSON request")
    call.add_argument("name", help="fully qualified service name, e.g. /veh1/drivers/gnss/get_status")
    call.add_argument("request", nargs="?", default="{}", help="request as JSON (default {})")
    call.add_argument("--type", help="service type (default: looked up in the graph)")
    call.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for the reply")
    add_connect_argument(call)
    call.set_defaults(func=run_call)


def run_list(args) -> int:
    ctx = open_context(args)
    try:
        entries = ctx.transport.graph_snapshot(1.0)
    finally:
        ctx.shutdown()
    for name, type_ in sorted({(n, t) for kind, _o, n, t in entries if kind == "service"}):
        print(f"{name} [{type_}]")
    return 0


def run_call(args) -> int:
    from carma import msgs
    from carma.core.node import Node

    try:
        request_json = json.loads(args.request)
    except json.JSONDecodeError as exc:
        raise CarmaError(f"request: invalid JSON at column {exc.colno}: {exc.msg}") from None
    ctx = open_context(args)
    try:
        type_name = args.type
        if type_name is None:
            for kind, _o, name, type_ in ctx.transport.graph_snapshot(1.0):
                if kind == "service" and name == args.name:
                    type_name = type_
                    break
        if type_name is None:
            raise CarmaError(f"service {args.name}: not found in the running system (give --type to call anyway)")
        srv = msgs.get_service(type_name)
        request = msgs.from_dict(srv.Request, request_json)
        node = ctx.add_node(Node, "carma_cli_service")
        response = node.create_client(srv, args.name).call(request, timeout_s=args.timeout)
        print(json.dumps(msgs.to_dict(response)))
    finally:
        ctx.shutdown()
    return 0
