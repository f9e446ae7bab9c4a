"""Frame sources, marker detection, pixel-to-world geometry and the per-camera pipeline."""
