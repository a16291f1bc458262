"""One scenario across processes: CARMA vehicle stacks in worker processes, in lockstep
with the world (``carma sim run NAME --workers N``, ``carma sim worker``).

- :mod:`.transport`: partitions (the world, each CARMA vehicle) and the barrier outbox;
- :mod:`.schedule`: when the barriers are;
- :mod:`.protocol`: the handshake (platform version, message definitions) and the
  barrier messages over Zenoh;
- :mod:`.coordinator` (the world's side) and :mod:`.worker` (a worker's side);
- :mod:`.placement`: which worker hosts which vehicle.

docs/ARCHITECTURE.md ("Lockstep") describes the protocol and why a distributed run gives
the same report as one process.
"""
