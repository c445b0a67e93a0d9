"""`grm stats`: what the labelling stages produced, as Markdown, JSON and PNG plots."""
