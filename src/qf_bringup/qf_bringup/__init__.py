"""Bringing a qf mission up: which nodes, grouped into which processes."""
