"""Playback in the browser (meshcat) and the PNG plots."""
