"""fieldtrack's pure numerical core."""
