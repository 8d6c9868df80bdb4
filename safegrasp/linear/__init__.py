"""Linear analysis of the stick-mode force loop with python-control (loaded on use: imports ``control``)."""
