"""The registered vo-gym scenarios, one per module."""

from envs.scenarios.crossing import CrossingConfig, CrossingEnv
from envs.scenarios.crowd import CrowdConfig, CrowdEnv
from envs.scenarios.highway import HighwayRampConfig, HighwayRampEnv
from envs.scenarios.highway_paper import HighwayPaperConfig, HighwayPaperEnv
from envs.scenarios.irregular import IrregularConfig, IrregularEnv
from envs.scenarios.replay import ReplayConfig, ReplayEnv
from envs.scenarios.scurve import SCurveConfig, SCurveEnv
from envs.scenarios.sharp_turn import SharpTurnConfig, SharpTurnEnv

__all__ = [
    "CrossingConfig",
    "CrossingEnv",
    "CrowdConfig",
    "CrowdEnv",
    "HighwayPaperConfig",
    "HighwayPaperEnv",
    "HighwayRampConfig",
    "HighwayRampEnv",
    "IrregularConfig",
    "IrregularEnv",
    "ReplayConfig",
    "ReplayEnv",
    "SCurveConfig",
    "SCurveEnv",
    "SharpTurnConfig",
    "SharpTurnEnv",
]
