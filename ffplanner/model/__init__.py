"""The multibody model: a URDF in Pinocchio, loop closures, locked joints, generated flexible
links, the true forward dynamics.
"""
