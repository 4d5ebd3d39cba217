"""The firmware's run-time fixed-point formats (firmware/core/ot_types.h), for every host module
that converts to or from them: Q11.20 for positions, speeds, accelerations and u, Q3.28 for
angles. A module of its own, with no imports: the messages and the bench read it."""

Q20 = 1 << 20
Q28 = 1 << 28
