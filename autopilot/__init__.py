"""autopilot package."""
