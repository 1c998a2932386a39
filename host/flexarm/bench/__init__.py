"""Benchmarks (`make bench`). Each `bench_NAME.py` module here has `main() -> int` that prints
its own table(s); `python -m flexarm.bench [NAME ...]` runs all of them or the named ones."""
