"""The embodiment scaling study: plans, the resumable runner, fits, figures and the report."""
