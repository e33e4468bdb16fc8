"""Package data: the shipped weights of the built-in image encoder (``image_encoder.pt`` and its ``.json``)."""
