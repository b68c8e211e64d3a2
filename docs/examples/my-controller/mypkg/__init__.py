"""A user's own pshal controllers."""
