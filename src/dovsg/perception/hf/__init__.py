"""Back ends on Hugging Face ``transformers`` (extra ``models``): detectors, segmenters, encoders.

Every class here loads from a model-hub id or a local folder written by ``save_pretrained``
and imports torch/transformers only when constructed.
"""
