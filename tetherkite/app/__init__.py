"""The application layer: scenarios, run, check, video, plots, proxy and the command line.

The only layer that sees all the others.
"""
