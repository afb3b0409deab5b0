"""Command-line tools (spas-*)."""
