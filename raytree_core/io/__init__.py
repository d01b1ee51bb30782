"""Input and output: image files written atomically, the command line."""
