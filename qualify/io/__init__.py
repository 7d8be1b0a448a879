"""Files at the edges, shared by campaign, run and sinks: atomic writes, strict JSON,
SHA-256 (files.py), and input tables read with clear errors (tables.py)."""
