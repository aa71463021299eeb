"""Command-line entry points of svea_control."""
