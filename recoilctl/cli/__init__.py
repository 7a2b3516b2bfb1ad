"""cli: the command line -- verbs and flags, their commands, their text for people, and the
console script.
"""
