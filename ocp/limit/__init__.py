"""limit: the physical-limit optimal-control problems (single shot, station-keeping burst),
their transcription and derivatives.
"""
