"""Layer 1: policies to ONNX / lookup tables / C headers; routes and rollouts to Programs."""
