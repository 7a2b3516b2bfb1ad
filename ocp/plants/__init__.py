"""plants: the plant models (planar3dof, planar6dof, quad3d, rig2d), their parameters and
signals, and trim.
"""
