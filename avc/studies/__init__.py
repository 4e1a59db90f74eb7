"""Studies: each a function returning a result (the command line and the report layer sit on top)."""
