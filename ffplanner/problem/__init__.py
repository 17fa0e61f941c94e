"""The optimal-control problem: the task file, output paths, objective terms, limits and sweep
parameters.
"""
