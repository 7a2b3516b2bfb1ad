"""analogy: the thesis's spring-mass-damper tuning (§3.2): the gain grid and its fits,
the tuning.
"""
