"""Studies: scripted experiments beyond the paper, each over the same model and task, writing their raw
numbers and figures (docs/extensions.md, docs/noise.md)."""
