"""Training: configuration, losses, the loop (single process or DistributedDataParallel),
checkpoints."""
