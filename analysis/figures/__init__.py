"""Scripts regenerating the paper's figures (``python -m analysis.figures.figN --out DIR``)."""
