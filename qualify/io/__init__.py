"""Reading input files: one place for what every reader must get right (clear errors that
name the file and never echo its contents)."""
