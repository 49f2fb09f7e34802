"""Stage 4, the overlay: the common triangulation of the surface and the embedded layout, with
provenance, patch labels and validity."""

from layoutopt.overlay.overlay import Overlay, build, build_overlay

__all__ = ["Overlay", "build", "build_overlay"]
