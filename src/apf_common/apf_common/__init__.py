"""Shared types and mechanisms of the APF stack (see README.md, Layout)."""
