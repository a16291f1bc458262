"""The speed harmonization server over real HTTP: a Starlette app on the service core.

:func:`create_app` mounts :data:`api.ENDPOINTS` as Starlette routes over one
:class:`SpeedHarmonizationService`; ``clock`` (default: monotonic seconds since the app was
built) is the ``now`` the service sees.  Unknown paths and wrong methods answer with the same
JSON errors as the service (``{"error": ...}``).  :func:`serve` runs it with uvicorn
(``carma infra speed-harmonization``); :func:`load_service` builds the service from a YAML
configuration file (the keys of :class:`ServiceParams`), validated with ``core.params``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

from carma.core.params import validate_params
from carma.infrastructure.speed_harmonization.api import ENDPOINTS, Endpoint, MAX_BODY_BYTES, error_reply, run_endpoint
from carma.infrastructure.speed_harmonization.corridor import load_corridor
from carma.infrastructure.speed_harmonization.errors import SpeedHarmonizationError
from carma.infrastructure.speed_harmonization.service import ServiceParams, SpeedHarmonizationService

__all__ = ["create_app", "load_service", "serve"]


def load_service(config: str | Path | Mapping[str, Any] | None = None, source: str = "") -> SpeedHarmonizationService:
    """A service from a configuration file path or mapping (None: the defaults)."""
    data: Any = {}
    if isinstance(config, (str, Path)):
        path = Path(config)
        source = source or str(path)
        if not path.is_file():
            raise SpeedHarmonizationError(f"speed harmonization config {path}: no such file")
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        except yaml.YAMLError as exc:
            raise SpeedHarmonizationError(f"{path}: not YAML: {exc}") from None
    elif config is not None:
        data = dict(config)
    params = validate_params(ServiceParams, data, source or "speed harmonization params")
    return SpeedHarmonizationService(params, load_corridor(params.route))


def create_app(service: SpeedHarmonizationService, clock: Callable[[], float] | None = None) -> Any:
    """The Starlette application of ``service``."""
    from starlette.applications import Starlette
    from starlette.exceptions import HTTPException
    from starlette.requests import Request
    from starlette.responses import Response
    from starlette.routing import Route

    if clock is None:
        origin = time.monotonic()

        def clock() -> float:
            return time.monotonic() - origin

    def respond(reply: Any) -> Response:
        headers = dict(reply.headers)
        body = reply.body_bytes()
        if body:
            headers["Content-Type"] = "application/json"
        return Response(body, status_code=reply.status, headers=headers)

    def route(endpoint: Endpoint) -> Route:
        async def handle(request: Request) -> Response:
            body = await request.body()
            if len(body) > MAX_BODY_BYTES:  # checked again by the handler; refuse before parsing
                service.count(endpoint.name)
                return respond(error_reply(service, 413, f"{endpoint.method} {request.url.path}: body of "
                                                         f"{len(body)} bytes exceeds {MAX_BODY_BYTES}"))
            vid = request.path_params.get("id", "")
            return respond(run_endpoint(service, endpoint, clock(), vid, body))

        return Route(endpoint.path, handle, methods=[endpoint.method], name=endpoint.name)

    async def http_error(request: Request, exc: Exception) -> Response:
        status = getattr(exc, "status_code", 500)
        if status == 405:
            text = f"{request.method} {request.url.path}: method not allowed"
        elif status == 404:
            text = f"{request.method} {request.url.path}: no such endpoint"
        else:
            text = f"{request.method} {request.url.path}: {getattr(exc, 'detail', exc)}"
        return respond(error_reply(service, status, text))

    app = Starlette(routes=[route(e) for e in ENDPOINTS], exception_handlers={HTTPException: http_error})
    app.state.service = service
    return app


def serve(service: SpeedHarmonizationService, host: str = "127.0.0.1", port: int = 8080,
          log_level: str = "warning") -> None:
    """Serve ``service`` with uvicorn until interrupted."""
    import uvicorn

    uvicorn.run(create_app(service), host=host, port=port, log_level=log_level)
