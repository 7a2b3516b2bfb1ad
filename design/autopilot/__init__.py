"""autopilot: the autopilot's cascade as a design -- loops, allocation, the mapping into
it, its parameter files and ranges, the feed-forward profile, its kinds.
"""
