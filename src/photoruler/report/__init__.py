"""Turn a Measurement into documents and pictures (JSON, CSV, annotated image, outlines)."""
