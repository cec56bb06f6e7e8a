"""Seam detection and weld path planning on camera images (no simulator imports)."""
