"""The ground client's one error type: the mission cannot go on (no vehicle, a refused command).

The message says which vehicle and what; `tetherkite mission` prints it and exits 1.
"""


class MissionError(RuntimeError):
    """The mission cannot go on; the message names the vehicle and the reason."""
