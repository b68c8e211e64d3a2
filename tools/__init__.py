"""The pshal command and everything a user sees: parsing, logging, progress, files, plots."""
