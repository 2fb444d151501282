"""Experiments beyond the paper, each a script over the same model and task (docs/extensions.md)."""
