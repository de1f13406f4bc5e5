"""`make bench`: every benchmarks/bench_*.py module's `main()` in turn; each prints its own figures."""
