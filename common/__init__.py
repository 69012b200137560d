"""The common layer: frames and rotations, the MAVLink endpoint with signing, shared config errors.

Everything above (sim, autopilot, mission, app) may import it; it imports none of them.
"""
