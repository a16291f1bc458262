"""``carma infra``: run infrastructure servers outside a simulation.

``carma infra speed-harmonization --port P [--host 127.0.0.1] [--config FILE] [--set KEY=VALUE]``
serves the speed harmonization server (Starlette + uvicorn) over real HTTP until Ctrl-C:
``POST /vehicles``, ``DELETE /vehicles/{id}``, ``POST /status/{id}``, ``GET /commands/{id}``
and ``GET /`` (counters).  ``--config`` is a YAML mapping of the server's parameters
(``carma.infrastructure.speed_harmonization.service.ServiceParams``: the corridor route,
the bottleneck, the advisory ramp); ``--set`` overrides one key (a YAML value).  A bad
configuration stops before serving with one line naming the file or argument and the key.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from carma.core.errors import ConfigError


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("infra", help="run infrastructure servers (speed harmonization)")
    verbs = parser.add_subparsers(dest="infra_verb", metavar="SERVER", required=True)
    sh = verbs.add_parser("speed-harmonization", help="serve the speed harmonization server over HTTP")
    sh.add_argument("--port", type=int, required=True, help="TCP port (0: any free port)")
    sh.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    sh.add_argument("--config", type=Path, default=None, metavar="FILE", help="YAML file of server parameters")
    sh.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override one server parameter (repeatable)")
    sh.add_argument("--log-level", default="warning", choices=("critical", "error", "warning", "info", "debug"),
                    help="uvicorn's log level (default warning)")
    sh.set_defaults(func=_speed_harmonization)


def server_config(config: Path | None, overrides: list[str]) -> tuple[dict[str, Any], str]:
    """The merged parameter mapping and its source description (file, then ``--set``)."""
    data: dict[str, Any] = {}
    source = "defaults"
    if config is not None:
        if not config.is_file():
            raise ConfigError(f"--config {config}: no such file")
        try:
            loaded = yaml.safe_load(config.read_text(encoding="utf-8")) or {}
        except yaml.YAMLError as exc:
            raise ConfigError(f"{config}: not YAML: {exc}") from None
        if not isinstance(loaded, dict):
            raise ConfigError(f"{config}: expected a mapping of server parameters")
        data.update(loaded)
        source = str(config)
    for item in overrides:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE")
        try:
            data[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {item!r}: the value is not YAML: {exc}") from None
        source = f"{source} + --set" if "--set" not in source else source
    return data, source


def _speed_harmonization(args: argparse.Namespace) -> int:
    from carma.infrastructure.speed_harmonization.http_app import load_service, serve

    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port {args.port}: must be in 0..65535")
    data, source = server_config(args.config, args.overrides)
    service = load_service(data, source)
    print(f"speed harmonization server on http://{args.host}:{args.port} "
          f"(corridor {service.corridor.name}, {service.corridor.length_m:.0f} m); Ctrl-C stops it",
          file=sys.stderr)
    serve(service, host=args.host, port=args.port, log_level=args.log_level)
    return 0
