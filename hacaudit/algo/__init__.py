"""Training (HAC-General with Teacher) and evaluation loops. No I/O here."""
