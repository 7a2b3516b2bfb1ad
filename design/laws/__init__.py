"""laws: the fixed-gain laws -- the thesis's PID and PD, LQR and pole placement -- with
their kinds and C modules.
"""
