"""Jujube Station: controller, session store, configuration and CLI."""

__version__ = "0.1.0"
