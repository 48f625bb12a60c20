"""rlspaace: transient response shaping for microgrid inverters (RL-SPAACE, SPAACE, baseline)."""

__version__ = "0.1.0"
