"""qualify: qualify flight actuators on a simulated electric load simulator (ELS)."""

from qualify._compile_cache import use_source_keyed_cache

__version__ = "0.1.0"

use_source_keyed_cache()
