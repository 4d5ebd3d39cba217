"""The messages between bench, plant and firmware: the LCM types and the protocol constants
generated from hil/msg, the registry of types by fingerprint, and the encoding of waypoint paths."""
