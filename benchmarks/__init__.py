"""Runner, metrics, statistics, reports and the performance and accuracy benchmarks."""
