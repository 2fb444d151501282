"""The figure file formats, apart from the plotting code so that ``cerebtorch figures --help``
lists them without loading matplotlib or torch."""

FORMATS = ("png", "svg", "pdf")
"""what :func:`cerebtorch.analysis.figures.write_paper_figures` writes: PNG at ``PNG_DPI`` dots per
inch, or vector SVG / PDF"""
