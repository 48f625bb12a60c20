"""Gymnasium environments of rlspaace; importing this package registers them.

    import gymnasium, rlspaace.env
    env = gymnasium.make("rlspaace/Setpoint-v0", scenario="scenarios/case1.yaml", inverter="IBR1")
    venv = gymnasium.make_vec("rlspaace/Setpoint-v0", num_envs=64, scenario="scenarios/case1.yaml")

See rlspaace.env.setpoint for the observation, action, reward and termination.
"""

from __future__ import annotations

import gymnasium

from rlspaace.env.setpoint import OBS_HIGH, OBS_LOW, OBS_NAMES, SetpointEnv, external_rows, run_policy

ENV_ID = "rlspaace/Setpoint-v0"

if ENV_ID not in gymnasium.registry:
    # make_vec(ENV_ID, num_envs=N) steps N plants per compiled call (rlspaace.env.batch)
    gymnasium.register(
        id=ENV_ID, entry_point="rlspaace.env.setpoint:SetpointEnv", vector_entry_point="rlspaace.env.batch:make_batch"
    )

__all__ = ["ENV_ID", "OBS_HIGH", "OBS_LOW", "OBS_NAMES", "SetpointEnv", "external_rows", "run_policy"]
