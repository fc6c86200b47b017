"""The low-level memory: detections lifted to 3-D, associated and fused into objects."""
