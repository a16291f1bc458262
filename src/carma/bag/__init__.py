"""Recording, inspection, playback, time series and replay of the platform's topics.

- :mod:`carma.bag.recorder`: topics to MCAP (``ros2msg`` schemas, CDR), in process
  through a transport tap or from a running system over Zenoh; crash-safe.
- :mod:`carma.bag.reader`: read a recording (file or rosbag2 directory), ``bag info``.
- :mod:`carma.bag.player`: publish a recording at its pace (or faster) onto a transport.
- :mod:`carma.bag.export`: per-vehicle time series (CSV) at the world step.
- :mod:`carma.bag.replay`: re-run recorded nodes on their recorded inputs and compare;
  :mod:`carma.bag.vehicle_replay`: the same for every node of one CARMA vehicle.

Like ``sim`` and ``report`` this package sits beside the vehicle stack: it sees only
topics (and the node parameters a recording documents).  Details: ``docs/RECORDING.md``.
"""

from carma.bag.errors import BagError
from carma.bag.reader import BagReader
from carma.bag.recorder import Recorder

__all__ = ["BagError", "BagReader", "Recorder"]
