"""Real-time odometry: the streaming ``Odometry`` object, inference backends (torch,
onnxruntime), ONNX export, and live input adapters."""
