"""Results and run folders: saving, loading, checking and exporting plans."""
