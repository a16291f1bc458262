"""Simulated drivers: they reach the simulated world only through the device-bus topics
under ``/<vehicle>/sim/`` and pass the same driver contract tests as real drivers.

Modules: :mod:`.gnss` (position), :mod:`.can` (OEM bus), :mod:`.controller` (longitudinal
controller), :mod:`.steering` (fake steering), :mod:`.radar` (forward radar),
:mod:`.comms` (DSRC and cellular radios).  Look drivers up by name through
:mod:`carma.drivers.registry` (``sim_gnss``, ``sim_can``, ...).
"""
