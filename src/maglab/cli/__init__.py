"""Command-line interface: one module per command group; they call the library and hold no algorithms."""
