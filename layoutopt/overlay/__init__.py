"""Stage 4, the overlay: the common triangulation of the surface and the embedded layout, with
provenance, patch labels and validity."""

from layoutopt.overlay.overlay import build, build_overlay
from layoutopt.overlay.record import Overlay

__all__ = ["Overlay", "build", "build_overlay"]
