"""The generalized-α transcription of the problem into one sparse NLP, and its initial guess."""
