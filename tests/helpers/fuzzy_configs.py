"""Fuzzy axis configurations the compiled-evaluator tests share: the two defaults and an odd,
narrow one (sample counts that are not the defaults', a short output universe)."""

from tetherkite.mission.control_config import ControllerConfig, FuzzyAxisConfig

CONFIGS = {
    "pitch-default": ("pitch", ControllerConfig().pitch),
    "yaw-default": ("yaw", ControllerConfig().yaw),
    "narrow-odd": (
        "pitch",
        FuzzyAxisConfig.model_validate(
            {
                "input1": {"limit": 1.5, "sigma": 0.2, "points": 77},
                "input2": {"limit": 3.0, "sigma": 1.5, "points": 51},
                "output": {"limit": 0.4, "sigma": 0.05, "points": 333},
            }
        ),
    ),
}
