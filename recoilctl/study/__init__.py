"""study: the study file -- its schema, parsing, overrides and built-in default, the
campaign's distributions and spreads -- and the stages' values built from it.
"""
