"""Speed harmonization: the infrastructure server CARMA v2 vehicles reach over cellular.

* :mod:`.service`: the transport-free core (sessions, status, commands), time injected;
* :mod:`.algorithm`: the advisory speeds (ramped variable speed advisories upstream of a
  bottleneck; the parameters and the method are in its docstring);
* :mod:`.corridor`: positions along the managed road from WGS-84, its speed limits;
* :mod:`.api`: the HTTP endpoints once, for both transports;
* :mod:`.http_app`: the Starlette app and uvicorn (``carma infra speed-harmonization``);
* :mod:`.app`: the simulated infrastructure app ``speed_harmonization`` (HTTP/1.1 frames
  over the cellular link model to the same core).
"""

from carma.infrastructure.speed_harmonization.algorithm import AlgorithmParams
from carma.infrastructure.speed_harmonization.errors import RequestError, SpeedHarmonizationError
from carma.infrastructure.speed_harmonization.service import ServiceParams, SpeedHarmonizationService

__all__ = ["AlgorithmParams", "ServiceParams", "SpeedHarmonizationService", "RequestError",
           "SpeedHarmonizationError"]
