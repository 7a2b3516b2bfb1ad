"""sweep: the study's own design over a space of study keys, judged nominally or by
campaign, and its Pareto front.
"""
