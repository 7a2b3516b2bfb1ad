"""job: the main job -- the pipeline, its run folder, the comparison of two runs -- and the
study verbs' results.
"""
