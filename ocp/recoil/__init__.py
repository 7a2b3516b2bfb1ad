"""recoil: the recoil pulses, the launchers that fire them and how their force enters each
plant.
"""
