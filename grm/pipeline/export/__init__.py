"""`grm export`: pairs as self-contained rows for other trainers, or in the authors' JSON format."""
