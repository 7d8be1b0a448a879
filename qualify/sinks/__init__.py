"""Where results go: run files, results.json, JUnit XML (no sink reads back into a simulation)."""
