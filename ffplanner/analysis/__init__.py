"""What a plan is worth: replays, the accuracy estimate and grid refinement, stable inversion,
zero dynamics, linearization.
"""
