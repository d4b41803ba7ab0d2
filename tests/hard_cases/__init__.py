"""Hard cases for numerical stability: scene builders with closed-form truth, and the cases
themselves (each returns its measured error and its bound; tests assert, benchmarks/stability.py
prints the table)."""
