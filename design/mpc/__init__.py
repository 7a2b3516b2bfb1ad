"""mpc: the preview MPC -- its horizon QP and the shot's phases, the design, the run-time
solve, its kind and its C module.
"""
