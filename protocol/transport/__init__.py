"""The transport under the contract: the Zenoh bus (`bus`, the only module that imports zenoh),
the process plumbing every node shares (`runtime`: arguments, logging, signals, waiting for the
clock), the acknowledged outbox (`outbox`) and the MAVLink UDP port conventions (`ports`).

`protocol/` outside this package is the contract itself: messages, their codec, keys, geometry,
frames, the camera and the scenario format, none of which knows how messages travel."""
