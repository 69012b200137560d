"""tetherkite package."""
