"""`grm annotate serve`: review and correct keyframes in a browser, the Rerun web viewer embedded in the page."""
