"""``carma node list``: nodes of a running system (over Zenoh)."""

from __future__ import annotations

from carma.cli._common import add_connect_argument, open_transport


def register(sub) -> None:
    parser = sub.add_parser("node", help="inspect nodes of a running system")
    verbs = parser.add_subparsers(dest="node_verb", metavar="ACTION", required=True)
    lst = verbs.add_parser("list", help="list nodes with their endpoints")
    lst.add_argument("-v", "--verbose", action="store_true", help="show each node's endpoints")
    lst.add_argument("--timeout", type=float, default=1.0, help="seconds to collect the graph")
    add_connect_argument(lst)
    lst.set_defaults(func=run_list)


def run_list(args) -> int:
    transport = open_transport(args)
    try:
        entries = transport.graph_snapshot(args.timeout)
    finally:
        transport.close()
    nodes = sorted({node for kind, node, _n, _t in entries if kind == "node"})
    # A lockstep run (carma sim run --workers) also says which process hosts each node.
    hosts = {node: name for kind, node, name, _t in entries if kind == "host"}
    for node in nodes:
        print(f"{node}  [{hosts[node]}]" if node in hosts else node)
        if args.verbose:
            for kind, owner, name, type_ in entries:
                if owner == node and kind not in ("node", "host"):
                    print(f"  {kind:<12} {name}  [{type_}]")
    return 0
