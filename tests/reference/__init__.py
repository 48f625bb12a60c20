"""Independent reference solutions used to validate the EMT engine.

`phasor`: three-phase 60 Hz phasor nodal solution of a `NetworkData` system.
`analytic`: closed-form step and sinusoidal responses of series RL, RC and RLC circuits.

Deliberately imports nothing from `rlspaace.emt` or `rlspaace.emt.assemble*`; only the
plain data classes of `rlspaace.network.data` (and the CIGRE data in the self-tests).
"""
