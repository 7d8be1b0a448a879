"""qualify: qualify flight actuators on a simulated electric load simulator (ELS)."""

__version__ = "0.1.0"
