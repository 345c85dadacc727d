"""Heading filters: the thesis filter (Konzept II), its baselines and peers."""
