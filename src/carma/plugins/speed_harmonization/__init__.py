"""The SpeedHarmonization guidance plug-in (:mod:`.plugin`): follows a speed harmonization
server's advisory speeds, reached over cellular HTTP."""

from carma.plugins.speed_harmonization.plugin import Command, SpeedHarmonizationParams, SpeedHarmonizationPlugin

__all__ = ["SpeedHarmonizationPlugin", "SpeedHarmonizationParams", "Command"]
