"""The GRM as an HTTP service (`grm serve`) and its clients (`grm.serve.client`)."""
