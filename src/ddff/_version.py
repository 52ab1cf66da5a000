"""The version of ddff (its one home)."""

__version__ = "0.1.0"
