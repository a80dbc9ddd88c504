"""Training: the loop behind train.py, the time budget, the precision a CPU runs, sweeps."""
